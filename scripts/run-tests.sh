#!/bin/sh
# Run every CMocka suite in BUILD/tests and every end-to-end script in tests/e2e/, JOBS at a
# time (default: the number of cores), then print one closing line "N passed, N failed".
# Exit status 1 when anything failed.
#
# The long cases (many-trial statistics, every pixel format through the fake camera, the
# full-frame session) run only with EIGCAL_LONG=1 (`make test-long`); otherwise EIGCAL_QUICK=1
# is set for the suites, which is what they test to skip them.
#
# EIGCAL_TEST_TIMES=FILE also writes one line per job to FILE, "NAME WALL USER SYS" in
# seconds (user and system CPU include the job's children), measured with /usr/bin/time.
#
# Usage: scripts/run-tests.sh BUILD            (everything)
#        scripts/run-tests.sh BUILD one NAME   (internal: run one suite or script)
set -u
B=${1:-build}
R="$B/test-results"

# timed FILE CMD...: run CMD; with EIGCAL_TEST_TIMES set, write "WALL USER SYS" to FILE.
timed() {
    f=$1; shift
    if [ -n "${EIGCAL_TEST_TIMES:-}" ] && [ -x /usr/bin/time ]; then
        /usr/bin/time -f "%e %U %S" -o "$f" "$@"
    else
        "$@"
    fi
}

# One job: a CMocka binary (test_*) or an e2e script (e2e/NAME); writes R/NAME.{log,res}
# where .res is "passed failed".
run_one() {
    name=$1
    case "$name" in
    e2e/*)
        s="tests/$name.sh"; base=$(basename "$name")
        log="$R/e2e-$base.log"
        if timed "$R/e2e-$base.time" env EIGCAL_BIN="$B/bin" EIGCAL_BUILD="$B" sh "$s" \
            >"$log" 2>&1; then
            echo "1 0" >"$R/e2e-$base.res"
        else
            echo "0 1" >"$R/e2e-$base.res"
        fi
        ;;
    *)
        log="$R/$name.log"
        timed "$R/$name.time" "$B/tests/$name" >"$log" 2>&1; rc=$?
        n_ok=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' "$log" | tail -n 1)
        n_bad=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' "$log" | tail -n 1)
        [ -n "$n_ok" ] || n_ok=0
        [ -n "$n_bad" ] || n_bad=0
        if [ "$rc" -ne 0 ] && [ "$n_bad" -eq 0 ]; then n_bad=1; fi
        echo "$n_ok $n_bad" >"$R/$name.res"
        ;;
    esac
}

if [ "${2:-}" = one ]; then
    run_one "$3"
    exit 0
fi

if [ "${EIGCAL_LONG:-}" = 1 ]; then unset EIGCAL_QUICK; else export EIGCAL_QUICK=1; fi
rm -rf "$R"; mkdir -p "$R"
jobs=${EIGCAL_TEST_JOBS:-$(nproc 2>/dev/null || echo 2)}
# The slowest first, so that the jobs end together: those of SLOW (the longest by CPU time,
# measured with EIGCAL_TEST_TIMES), then the rest. A script on the wall clock (it says
# "# eigcal-test: serial") runs beside the pool (below); one that says "# eigcal-test:
# library" (tests/e2e/lib.sh) is sourced by the others and never run.
SLOW="test_extract e2e/effects test_pipeline test_remap e2e/python e2e/calibrate_session
e2e/validate e2e/firmware e2e/rectify_lut test_remap_small e2e/extract e2e/outputs
e2e/readme_commands test_validate e2e/calibrate_refuse test_render e2e/lut_refuse test_lm
e2e/calibrate e2e/export_wide"
all_jobs() {
    for s in tests/e2e/*.sh; do
        [ -f "$s" ] && ! grep -q '^# eigcal-test: \(serial\|library\)' "$s" \
            && echo "e2e/$(basename "$s" .sh)"
    done
    for t in "$B"/tests/test_*; do [ -x "$t" ] && basename "$t"; done
}
all_jobs >"$R/jobs"
# The scripts on the fake camera's wall clock (they say "# eigcal-test: serial") run beside
# the pool, two at a time (one per core of a two-core machine, at most as many as JOBS), the
# longest first, at the normal priority while the pool runs at nice 19: each of them is
# mostly waiting on the fake camera's clock and gets a core the moment it wakes, the pool
# takes what they leave (the kernel's fair scheduler, nice weight 15 against 1024), so they
# no longer add their wall time after the pool. None shares a device, port or file with
# another job (the fake camera and screens are in-process shims, the ports are chosen by the
# kernel, the folders are mktemp's). Only capture.sh measures a latency (the fake camera's
# frames carry their own timestamps). EIGCAL_TEST_SERIAL_AFTER=1: the old order, the serial
# scripts after the pool.
SERIAL="e2e/capture e2e/capture_http e2e/capture_drm e2e/capture_controls"
for s in tests/e2e/*.sh; do
    [ -f "$s" ] && grep -q '^# eigcal-test: serial' "$s" && echo "e2e/$(basename "$s" .sh)"
done >"$R/serial"
sjobs=2; [ "$jobs" -lt 2 ] && sjobs=$jobs
run_serial() {
    {
        for j in $SERIAL; do grep -qx "$j" "$R/serial" && echo "$j"; done
        for j in $(cat "$R/serial"); do echo " $SERIAL " | grep -q " $j " || echo "$j"; done
    } | xargs -P "$sjobs" -n 1 sh "$0" "$B" one
}
run_pool() {
    {
        for j in $SLOW; do grep -qx "$j" "$R/jobs" && echo "$j"; done
        for j in $(cat "$R/jobs"); do echo " $SLOW " | tr '\n' ' ' | grep -q " $j " || echo "$j"; done
    } | nice -n 19 xargs -P "$jobs" -n 1 sh "$0" "$B" one
}
if [ "${EIGCAL_TEST_SERIAL_AFTER:-}" = 1 ]; then
    run_pool
    run_serial
else
    run_serial &
    serial_pid=$!
    run_pool
    wait "$serial_pid"
fi

passed=0; failed=0; failures=""
for t in "$B"/tests/test_*; do
    [ -x "$t" ] || continue
    name=$(basename "$t")
    read -r n_ok n_bad <"$R/$name.res" || { n_ok=0; n_bad=1; }
    passed=$((passed + n_ok)); failed=$((failed + n_bad))
    if [ "$n_bad" -ne 0 ]; then
        failures="$failures $name"
        grep -vE '^\[ (RUN|      OK) ' "$R/$name.log" | tail -n 40
        echo "FAIL $name ($n_ok passed, $n_bad failed)"
    else
        echo "ok   $name ($n_ok tests)"
    fi
done
for s in tests/e2e/*.sh; do
    [ -f "$s" ] && ! grep -q '^# eigcal-test: library' "$s" || continue
    name=$(basename "$s" .sh)
    read -r n_ok n_bad <"$R/e2e-$name.res" || { n_ok=0; n_bad=1; }
    passed=$((passed + n_ok)); failed=$((failed + n_bad))
    if [ "$n_bad" -ne 0 ]; then
        failures="$failures e2e/$name"
        tail -n 30 "$R/e2e-$name.log"; echo "FAIL e2e/$name (log: $R/e2e-$name.log)"
    else
        echo "ok   e2e/$name"
    fi
done
if [ -n "${EIGCAL_TEST_TIMES:-}" ]; then
    for f in "$R"/*.time; do
        [ -f "$f" ] && echo "$(basename "$f" .time) $(tail -n 1 "$f")"
    done >"$EIGCAL_TEST_TIMES"
fi
[ -n "$failures" ] && echo "failing:$failures"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
