#!/bin/sh
# eigcal-test: serial (the fake camera runs on the wall clock)
# End to end: eigcal-capture locks the fake camera's controls (tests/shim/fakecam.c) and puts
# them back at exit; a camera whose controls cannot be set is reported and its automatic
# exposure, which keeps pumping between the white and the stripes frames, is caught by the
# white-level check (retakes, then a clear error); an automatic exposure that drifts by
# itself is stopped by the lock and only by it; a white screen at the top of the camera's
# range is warned about. The retake that succeeds is tested frame by
# frame in tests/test_capture_run.c.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir capture-controls
e2e_fake_devices
export EIGCAL_FAKECAM_FPS=60
cap() { enters 1 | LD_PRELOAD="$SHIM" timeout 60 "$BIN/eigcal-capture" --warmup 0.2 --period 100 \
    --no-feedback --display fb:/dev/fb0 --positions 1 --angles 0,90 --timeout 2 "$@"; }
start=$(date +%s)

# 1. Everything locks (with --mains 50), and goes back as it was at exit.
EIGCAL_FAKECAM_CTRL_STATE="$T/state1" cap --mains 50 -o "$T/s1" > "$T/out1" 2> "$T/err1" ||
    { cat "$T/out1" "$T/err1"; fail "capture with locked controls failed"; }
grep -q "^eigcal-capture: camera controls: exposure locked at [0-9]* x 100 us, exposure priority off, gain locked at 32, white balance locked at 4600 K, power-line filter 50 Hz$" "$T/err1" ||
    { cat "$T/err1"; fail "locked controls not reported on stderr"; }
grep -q "not locked\|taking it again" "$T/err1" && fail "unexpected warning or retake"
grep -q "^eigcal-capture: camera controls put back as they were (8)" "$T/err1" || fail "controls not put back"
# the fake's defaults: aperture-priority auto exposure (3), priority, autogain and auto
# white balance on, power-line filter disabled (0)
grep -qx "exposure_auto=3 exposure_priority=1 autogain=1 auto_white_balance=1 power_line=0" "$T/state1" ||
    { cat "$T/state1"; fail "controls not restored"; }
[ "$(check_session "$T/s1")" -eq 4 ] || fail "locked: expected 4 frames"
echo "ok locked and restored: $(sed -n 's/^eigcal-capture: camera controls: //p' "$T/err1")"

# 2. Controls that cannot be set: a warning naming each, then the automatic exposure moves the
# white level of the stripes frames (centre-weighted metering) and the run stops with what to
# do; the frames before are kept.
set +e
EIGCAL_FAKECAM_CTRL=readonly cap -o "$T/s2" > "$T/out2" 2> "$T/err2"; rc=$?
set -e
[ "$rc" -eq 1 ] || { cat "$T/err2"; fail "readonly controls: exit $rc, expected 1"; }
grep -q "^eigcal-capture: warning: camera controls not locked: exposure (refused: Permission denied), exposure priority (refused: Permission denied), gain (refused: Permission denied), white balance (refused: Permission denied)" "$T/err2" ||
    { cat "$T/err2"; fail "refused controls not reported"; }
[ "$(grep -c "the white level moved to [0-9]*% of the white frame's; taking it again" "$T/err2")" -eq 3 ] ||
    { cat "$T/err2"; fail "readonly: expected 3 retakes"; }
grep -q "^eigcal-capture: error: position 0: stripes at 0 degrees: the white level is [0-9]*% of the position's white frame (more than 8% off) in 4 takes: .*lock them by hand" "$T/err2" ||
    { cat "$T/err2"; fail "readonly: unclear error"; }
[ "$(check_session "$T/s2")" -eq 2 ] || fail "readonly: expected the white and black frames"
echo "ok controls that cannot be set: reported, 3 retakes, then a clear error"

# 3. No controls at all: said, same outcome (not under EIGCAL_QUICK: the path of 2).
if [ -z "${EIGCAL_QUICK:-}" ]; then
set +e
EIGCAL_FAKECAM_CTRL=none cap -o "$T/s3" > /dev/null 2> "$T/err3"; rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "^eigcal-capture: camera controls: none locked" "$T/err3" &&
    grep -q "not locked: exposure (no control), gain (no control), white balance (no control);" "$T/err3" ||
    { cat "$T/err3"; fail "no controls: not reported"; }
echo "ok no controls: reported"
fi

# 4. An automatic exposure that also wanders (30%, 4 s period): locked, the run is clean and
# every stripes frame at the white level; with --no-lock the white level moves.
EIGCAL_FAKECAM_AE_DRIFT=0.3 cap -o "$T/s4" > /dev/null 2> "$T/err4" || { cat "$T/err4"; fail "drift with lock failed"; }
grep -q "taking it again" "$T/err4" && { cat "$T/err4"; fail "drift with lock: retakes"; }
set +e
EIGCAL_FAKECAM_AE_DRIFT=0.3 cap --no-lock -o "$T/s5" > /dev/null 2> "$T/err5"; rc=$?
set -e
# Caught: a stripes frame retaken for its white level, or the error after the retakes (the
# drift's phase follows the wall clock, so a retake may land back on the white level).
if [ "$rc" -eq 1 ]; then
    grep -q "the white level is [0-9]*% of the position's white frame" "$T/err5" ||
        { cat "$T/err5"; fail "drift without lock: failed, but not for the white level"; }
else
    [ "$rc" -eq 0 ] && grep -q "the white level moved to [0-9]*% of the white frame's; taking it again" "$T/err5" ||
        { cat "$T/err5"; fail "drift without lock: not caught (exit $rc)"; }
fi
grep -q "camera controls" "$T/err5" && fail "--no-lock touched the controls"
echo "ok drift stopped by the lock only"

# 5. A white screen at the top of the camera's range (the picture 8 times as bright whatever
# the controls): a warning per position with what to do, while the capture goes on; the
# normal exposure of case 1 gave none.
grep -q "at the top of the camera's range" "$T/err1" && fail "a normal white was called overexposed"
EIGCAL_FAKECAM_EXPOSURE_SCALE=8 cap -o "$T/s6" > /dev/null 2> "$T/err6" ||
    { cat "$T/err6"; fail "capture with an overexposed white failed"; }
grep -q "^eigcal-capture: warning: position 0: the white screen reads 25[3-5] of 255, at the top of the camera's range .*lower the exposure or gain" "$T/err6" ||
    { cat "$T/err6"; fail "overexposed white not reported"; }
echo "ok overexposed white reported: $(grep -o "reads [0-9]* of 255" "$T/err6")"
echo "all control checks passed in $(( $(date +%s) - start )) s"
