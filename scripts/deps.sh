#!/bin/sh
# Install the Debian packages eigcal needs, or print the exact apt-get line when not root.
# Usage: scripts/deps.sh [extra-package...]
#        scripts/deps.sh --cross-linux [extra-package...]   (make cross-linux: the ARM Linux
#            cross toolchains, the arm64 and armhf libraries and qemu-user, added to the rest)
# Required packages stop the build when missing; optional ones (qemu for the firmware test,
# chromium for the browser capture test) are installed when we are root and otherwise only
# reported.
set -u
# The board builds link what the native tools link (libpng, jansson, cairo, libjpeg), from
# Debian's multiarch packages of the foreign architectures arm64 and armhf.
archs=""
cross=""
if [ "${1:-}" = --cross-linux ]; then
    shift
    archs="arm64 armhf"
    cross="gcc-aarch64-linux-gnu gcc-arm-linux-gnueabihf qemu-user"
    for a in $archs; do
        cross="$cross libc6-dev:$a libpng-dev:$a libjansson-dev:$a libjpeg62-turbo-dev:$a libcairo2-dev:$a libdrm-dev:$a"
    done
fi
required="$cross pkg-config python3 python3-numpy python3-yaml python3-opencv python3-mrcal libcmocka-dev liblapacke-dev libjansson-dev libpng-dev libcairo2-dev libgsl-dev libjpeg62-turbo-dev libdrm-dev gcc-arm-none-eabi libnewlib-arm-none-eabi $*"
optional="qemu-system-arm chromium"
missing_of() {
    out=""
    for p in $1; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || out="$out $p"
    done
    echo "$out"
}
missing=$(missing_of "$required")
opt_missing=$(missing_of "$optional")
[ -z "$missing" ] && [ -z "$opt_missing" ] && exit 0
if [ "$(id -u)" = 0 ]; then
    echo "eigcal: installing missing packages:$missing $opt_missing" >&2
    export DEBIAN_FRONTEND=noninteractive
    for a in $archs; do
        dpkg --print-foreign-architectures | grep -qx "$a" || dpkg --add-architecture "$a"
    done
    apt-get update -qq >/dev/null
    if [ -n "$missing" ] && ! apt-get install -y -qq --no-install-recommends $missing >/dev/null; then
        echo "eigcal: error: apt-get could not install:$missing" >&2
        exit 1
    fi
    # One at a time: an optional package a distribution lacks must not stop the others.
    for p in $opt_missing; do
        apt-get install -y -qq --no-install-recommends "$p" >/dev/null 2>&1 ||
            echo "eigcal: warning: could not install $p (the tests that need it are skipped)" >&2
    done
    exit 0
fi
if [ -n "$missing" ]; then
    echo "eigcal: error: missing Debian packages. Install them with:" >&2
    [ -n "$archs" ] && echo "  sudo dpkg --add-architecture arm64 && sudo dpkg --add-architecture armhf && sudo apt-get update" >&2
    echo "  sudo apt-get install -y$missing$opt_missing" >&2
    exit 1
fi
echo "eigcal: note: optional$opt_missing not installed (sudo apt-get install -y$opt_missing); the tests that need them are skipped" >&2
exit 0
