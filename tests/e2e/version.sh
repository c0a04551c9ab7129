#!/bin/sh
# Every tool answers --version with "eigcal-TOOL VERSION" (the Makefile's VERSION), exit 0,
# and takes -q and --quiet (the shared parser): "-q --version" says the same, and with an
# unknown option after it the usage error (exit 2) names that option, not -q.
set -eu
BIN=${EIGCAL_BIN:-build/bin}
want=$(sed -n 's/^VERSION *:= *//p' Makefile)
[ -n "$want" ] || { echo "FAIL: no VERSION in the Makefile"; exit 1; }
n=0
for t in "$BIN"/eigcal-*; do
    name=$(basename "$t")
    out=$("$t" --version) || { echo "FAIL: $name --version exited $?"; exit 1; }
    [ "$out" = "$name $want" ] || { echo "FAIL: $name --version said '$out', expected '$name $want'"; exit 1; }
    for q in -q --quiet; do
        out=$("$t" $q --version) || { echo "FAIL: $name $q --version exited $?"; exit 1; }
        [ "$out" = "$name $want" ] || { echo "FAIL: $name $q --version said '$out'"; exit 1; }
        rc=0
        err=$("$t" $q --no-such-option 2>&1 >/dev/null) || rc=$?
        [ "$rc" -eq 2 ] || { echo "FAIL: $name $q --no-such-option exited $rc, expected 2"; exit 1; }
        case $err in *"--no-such-option"*) ;; *) echo "FAIL: $name: the usage error does not name the unknown option: $err"; exit 1 ;; esac
        case $err in *"$q'"*|*"$q "*|*"$q") echo "FAIL: $name does not know $q: $err"; exit 1 ;; esac
    done
    "$t" --help | grep -q -- "-q, --quiet" || { echo "FAIL: $name --help does not list -q, --quiet"; exit 1; }
    n=$((n + 1))
done
[ "$n" -ge 9 ] || { echo "FAIL: only $n tools in $BIN"; exit 1; }
echo "version: $n tools say $want and take -q"
