#!/bin/sh
# Every tool answers --version with "eigcal-TOOL VERSION" (the Makefile's VERSION), exit 0.
set -eu
BIN=${EIGCAL_BIN:-build/bin}
want=$(sed -n 's/^VERSION *:= *//p' Makefile)
[ -n "$want" ] || { echo "FAIL: no VERSION in the Makefile"; exit 1; }
n=0
for t in "$BIN"/eigcal-*; do
    name=$(basename "$t")
    out=$("$t" --version) || { echo "FAIL: $name --version exited $?"; exit 1; }
    [ "$out" = "$name $want" ] || { echo "FAIL: $name --version said '$out', expected '$name $want'"; exit 1; }
    n=$((n + 1))
done
[ "$n" -ge 9 ] || { echo "FAIL: only $n tools in $BIN"; exit 1; }
echo "version: $n tools say $want"
