#!/bin/sh
# Install the Debian packages eigcal needs, or print the exact apt-get line when not root.
# Usage: scripts/deps.sh [extra-package...]
set -u
pkgs="pkg-config libcmocka-dev liblapacke-dev libjansson-dev libpng-dev libcairo2-dev libgsl-dev libjpeg62-turbo-dev $*"
missing=""
for p in $pkgs; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ]; then
    echo "eigcal: installing missing packages:$missing" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends $missing >/dev/null || {
        echo "eigcal: error: apt-get could not install:$missing" >&2; exit 1; }
else
    echo "eigcal: error: missing Debian packages. Install them with:" >&2
    echo "  sudo apt-get install -y$missing" >&2
    exit 1
fi
