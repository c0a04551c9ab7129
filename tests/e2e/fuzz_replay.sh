#!/bin/sh
# Replay the committed fuzz corpus (tests/fuzz/corpus/NAME/: small valid seeds and every input
# that once crashed or hung a reader) through each harness tests/fuzz/NAME.c, built with
# ASan and UBSan and a plain main (tests/fuzz/replay.c) as EIGCAL_BUILD/fuzz-replay/NAME.
# Any sanitizer report, leak or broken harness property aborts the replay and fails here.
set -u
. "$(dirname "$0")/lib.sh"
e2e_tmpdir fuzz-replay
B=$BUILD

n=0
for src in tests/fuzz/fuzz_*.c; do
    name=$(basename "$src" .c)
    bin="$B/fuzz-replay/$name"
    [ -x "$bin" ] || fail "$bin is not built (make $bin)"
    [ -d "tests/fuzz/corpus/$name" ] || fail "no corpus tests/fuzz/corpus/$name"
    mkdir -p "$T/$name"
    out=$(TMPDIR="$T/$name" ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
          UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
          "$bin" "tests/fuzz/corpus/$name" 2>&1) || { printf '%s\n' "$out" | tail -n 40; fail "$name"; }
    echo "$name: $out"
    count=$(printf '%s\n' "$out" | sed -n 's/^fuzz replay: \([0-9]*\) inputs$/\1/p')
    [ -n "$count" ] && [ "$count" -gt 0 ] || fail "$name replayed no inputs"
    n=$((n + 1))
done
[ "$n" -ge 4 ] || fail "only $n harnesses"
echo "fuzz replay: $n harnesses"
