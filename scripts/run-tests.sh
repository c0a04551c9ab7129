#!/bin/sh
# Run every CMocka suite in BUILD/tests and every end-to-end script in tests/e2e/, then
# print one closing line "N passed, N failed". Exit status 1 when anything failed.
set -u
B=${1:-build}
passed=0; failed=0; failures=""
for t in "$B"/tests/test_*; do
    [ -x "$t" ] || continue
    name=$(basename "$t")
    out=$("$t" 2>&1); rc=$?
    n_ok=$(printf '%s\n' "$out" | sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' | tail -n 1)
    n_bad=$(printf '%s\n' "$out" | sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' | tail -n 1)
    [ -n "$n_ok" ] || n_ok=0
    [ -n "$n_bad" ] || n_bad=0
    if [ "$rc" -ne 0 ] && [ "$n_bad" -eq 0 ]; then n_bad=1; fi
    passed=$((passed + n_ok)); failed=$((failed + n_bad))
    if [ "$rc" -ne 0 ]; then
        failures="$failures $name"
        printf '%s\n' "$out" | grep -vE '^\[ (RUN|      OK) ' | tail -n 40
        echo "FAIL $name ($n_ok passed, $n_bad failed)"
    else
        echo "ok   $name ($n_ok tests)"
    fi
done
for s in tests/e2e/*.sh; do
    [ -f "$s" ] || continue
    name=$(basename "$s" .sh)
    log="$B/e2e-$name.log"
    if EIGCAL_BIN="$B/bin" EIGCAL_BUILD="$B" sh "$s" >"$log" 2>&1; then
        passed=$((passed + 1)); echo "ok   e2e/$name"
    else
        failed=$((failed + 1)); failures="$failures e2e/$name"
        tail -n 30 "$log"; echo "FAIL e2e/$name (log: $log)"
    fi
done
[ -n "$failures" ] && echo "failing:$failures"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
