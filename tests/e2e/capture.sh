#!/bin/sh
# eigcal-test: serial (it measures the display-to-camera latency on the wall clock)
# End to end: the real eigcal-capture against a fake V4L2 camera filming a fake framebuffer
# through a virtual fisheye lens (tests/shim/fakecam.c, LD_PRELOAD). A closed loop
# (capture -> extract -> calibrate recovers the virtual lens), then pixel formats,
# multi-planar, a driver that changes the size, EINTR/EIO, a vanishing device, Ctrl-C,
# --resume, a full disk, --display none, usage errors, a read-only folder and a missing
# camera. The state machine itself is tested frame by frame in tests/test_capture_run.c.
set -eu
. "$(dirname "$0")/lib.sh"
B=$BUILD
T=$(mktemp -d "${TMPDIR:-/tmp}/eigcal-e2e-capture.XXXXXX")
trap 'umount "$T/small" 2>/dev/null || true; umount "$T/ro" 2>/dev/null || true; rm -rf "$T"' EXIT
e2e_fake_devices

# The fake camera's lens (the shim's default, spelled out): stereographic, f0 150,
# u0 322.5, v0 237.5, f 125 px, 640x480, field stop 190 degrees.
LENS=stereographic:150:322.5:237.5:125
# EIGCAL_RUN: a command prefix for every tool (make test-cross-linux: qemu-aarch64 -L
# /usr/aarch64-linux-gnu); the shim then reaches the tool only through the variable
# EIGCAL_PRELOAD_ENV names (QEMU_SET_ENV=LD_PRELOAD: the guest's environment), never the
# host's timeout and env. EIGCAL_CAPTURE_KEEP=DIR: the closed loop runs without camera noise
# (whose draws follow the wall clock) and its session, lines and calibration are copied to
# DIR, for comparing two builds.
RUN=${EIGCAL_RUN:-}
PRE="${EIGCAL_PRELOAD_ENV:-LD_PRELOAD}=$SHIM"
KEEP=${EIGCAL_CAPTURE_KEEP:-}
# (an emulated run is five to twenty times slower: longer limits per capture, per pattern
# and for the first position of the Ctrl-C run)
TMO=60; [ -n "$RUN" ] && TMO=300
SLOW=; [ -n "$RUN" ] && SLOW="--timeout 60"
PATTERN_TMO=1; [ -n "$RUN" ] && PATTERN_TMO=60 # (a step that gives its own --timeout)
# 60 frames per second and a short warm-up keep the runs quick; latency 3 frames = 50 ms.
export EIGCAL_FAKECAM_FPS=60
cap() { env "$PRE" EIGCAL_FAKECAM_LENS=$LENS timeout $TMO $RUN "$BIN/eigcal-capture" --warmup 0.2 $SLOW "$@"; }
# 1. The closed loop: 6 positions (the feedback after each is checked with --resume below;
# EIGCAL_QUICK: 3, as few as still calibrate within the tolerances, as in capture_http.sh).
NPOS=6
[ -n "${EIGCAL_QUICK:-}" ] && NPOS=3
start=$(date +%s)
[ -n "$KEEP" ] && export EIGCAL_FAKECAM_NOISE=0
enters $NPOS | cap --display fb:/dev/fb0 --positions $NPOS --period 100 --no-feedback \
    -o "$T/s1" > "$T/out1.txt" 2> "$T/err1.txt" || { cat "$T/out1.txt" "$T/err1.txt"; fail "closed-loop capture failed"; }
cat "$T/out1.txt"
unset EIGCAL_FAKECAM_NOISE
n=$(check_session "$T/s1")
[ "$n" -eq $((6 * NPOS)) ] || fail "expected $((6 * NPOS)) frames, got $n"
grep -qx "image 640 480" "$T/s1/session.txt" || fail "bad image line"
grep -q "display-to-camera latency: [0-9]* ms" "$T/out1.txt" || fail "no latency report"
lat=$(sed -n 's/display-to-camera latency: \([0-9]*\) ms.*/\1/p' "$T/out1.txt")
# 3 frames at 60 fps: the first frame exposed 3 frame periods after the pan that shows it
# comes 50..67 ms after it (the pan falls somewhere in a frame period); slack below for a
# tool that reads its clock late on a loaded machine. (The fake camera's picture changes
# when its pan ioctl returns: its own conversion of the picture, milliseconds and more under
# load, once made this read 13-21 ms.) Under an emulator (EIGCAL_RUN) the tool runs several
# times slower than the fake camera's clock: there only the upper bound holds.
lo=25; [ -n "$RUN" ] && lo=1
[ "$lat" -ge "$lo" ] && [ "$lat" -le 90 ] || fail "latency $lat ms, expected about 50-67"
grep -q "^eigcal-capture: camera controls: exposure locked at [0-9]* x 100 us, exposure priority off, gain locked at 32, white balance locked at 4600 K" "$T/err1.txt" || fail "exposure not locked"
grep -q "camera controls not locked" "$T/err1.txt" && fail "a control reported not locked"
echo "closed-loop capture: $(( $(date +%s) - start )) s"

$RUN "$BIN/eigcal-extract" "$T/s1" -o "$T/lines1.txt" > "$T/ext1.txt" || fail "eigcal-extract failed on the capture"
nl=$(grep -c '^line ' "$T/lines1.txt")
echo "lines extracted: $nl"
[ "$nl" -ge 100 ] || fail "only $nl lines from the capture"
check_fake_lens "$T/s1" "$T/calib.json"
if [ -n "$KEEP" ]; then
    mkdir -p "$KEEP" && cp -r "$T/s1" "$KEEP/session" && cp "$T/lines1.txt" "$KEEP/lines.txt" &&
        cp "$T/calib.json" "$KEEP/calib.json" || fail "cannot copy the closed loop's results to $KEEP"
fi

# 2. Formats and drivers, one position of two angles each: frames of the right size.
one() { # NAME EXPECTED_IMAGE_LINE ENV...
    name=$1; want=$2; shift 2
    enters 1 | env "$@" "$PRE" EIGCAL_FAKECAM_LENS=$LENS timeout $TMO $RUN "$BIN/eigcal-capture" $SLOW \
        --warmup 0.2 --display fb:/dev/fb0 --positions 1 --angles 0,90 --period 100 --no-feedback \
        -o "$T/$name" > "$T/$name.out" 2>&1 || { cat "$T/$name.out"; fail "$name: capture failed"; }
    [ "$(check_session "$T/$name")" -eq 4 ] || fail "$name: expected 4 frames"
    grep -qx "$want" "$T/$name/session.txt" || fail "$name: expected '$want'"
    echo "ok $name: $(grep '^camera:' "$T/$name.out")"
}
# (every conversion is also covered by test_capture; EIGCAL_QUICK, as in make sanitize, keeps
# two of these runs)
if [ -z "${EIGCAL_QUICK:-}" ]; then
    one grey "image 640 480" EIGCAL_FAKECAM_FORMAT=GREY EIGCAL_FAKECAM_FB=800x480x24
    one mjpeg "image 640 480" EIGCAL_FAKECAM_FORMAT=MJPG
fi
# the preference order: Y16 wins over MJPG listed first; a 16 bpp framebuffer
one y16 "image 640 480" EIGCAL_FAKECAM_FORMAT=MJPG,UYVY,Y16 EIGCAL_FAKECAM_FB=800x480x16
grep -q "Y16  640x480" "$T/y16.out" || fail "Y16 not preferred to MJPG and UYVY"
one bayer8 "image 320 240" EIGCAL_FAKECAM_FORMAT=RGGB
# multi-planar two-plane NV12M, a driver that answers 800x600 to a 1280x720 request,
# EINTR on every third call, damaged frames and DQBUF errors
enters 1 | EIGCAL_FAKECAM_MPLANE=1 EIGCAL_FAKECAM_FORMAT=NM12 EIGCAL_FAKECAM_SIZE_OVERRIDE=800x600 \
    EIGCAL_FAKECAM_EINTR=1 EIGCAL_FAKECAM_EIO=7 EIGCAL_FAKECAM_DQBUF_EIO=11 \
    cap --display fb:/dev/fb0 --positions 1 --angles 0,90 --period 100 --no-feedback \
    --size 1280x720 -o "$T/mp" > "$T/mp.out" 2>&1 || { cat "$T/mp.out"; fail "mplane/faults: capture failed"; }
[ "$(check_session "$T/mp")" -eq 4 ] || fail "mplane: expected 4 frames"
grep -qx "image 800 600" "$T/mp/session.txt" || fail "the driver's size answer was not honoured"
grep -q "multi-planar" "$T/mp.out" || fail "not reported multi-planar"
grep -q "the driver's answer" "$T/mp.out" || fail "size change not reported"
grep -q "damaged" "$T/mp.out" || fail "no damaged-frame count"
echo "ok multi-planar + size change + EINTR + EIO"

# 3. The device vanishes during position 1: exit 1, a clear message, the session valid and
# listing only frames that exist.
set +e
enters 3 | EIGCAL_FAKECAM_VANISH_AFTER=150 cap --display fb:/dev/fb0 --positions 3 --period 100 \
    --no-feedback -o "$T/van" > "$T/van.out" 2> "$T/van.err"; rc=$?
set -e
cat "$T/van.err"
[ "$rc" -eq 1 ] || fail "vanished device: exit $rc, expected 1"
grep -q "eigcal-capture: error: the camera /dev/video0 vanished" "$T/van.err" || fail "unclear vanish message"
n=$(check_session "$T/van")
[ "$n" -ge 6 ] && [ "$n" -lt 18 ] || fail "vanish: $n frames, expected a partial session"
$RUN "$BIN/eigcal-extract" "$T/van" -o "$T/lines_van.txt" > /dev/null || fail "the partial session does not extract"
echo "ok vanish: $n frames kept"

# 4. --resume: a capture that stopped in its first position (only the white frame saved;
# made by hand, so it does not depend on the machine's speed) resumes by taking position 0
# again, removing the temporary files a killed run left, with the coverage feedback and its
# picture; with no session at all, --resume says there is nothing to resume. (Resuming after
# complete positions, the vanished camera's partial session and the feedback after each
# position are covered frame by frame in test_capture_run.)
mkdir "$T/early"
cp "$T/van/p000_white.png" "$T/early/"
cp "$T/van/p000_white.png" "$T/early/p000_black.png.tmpAb12Cd"
printf 'eigcal-session 1\nimage 640 480\nframe position=0 pattern=white file=p000_white.png\n' \
    > "$T/early/session.txt"
enters 1 | cap --display fb:/dev/fb0 --positions 1 --period 100 --coverage "$T/cov.png" --resume \
    -o "$T/early" > "$T/early.out" 2>&1 || { cat "$T/early.out"; fail "resume after an early stop failed"; }
n1=$(check_session "$T/early")
grep -q "^removed 1 temporary files left by an interrupted run" "$T/early.out" || fail "early resume: temporary file not reported"
grep -q "^resuming .*: 0 frames in 0 positions; adding positions 0..0" "$T/early.out" || fail "early resume: counts before the drop"
grep -q "^coverage after position 0: [0-9]* lines" "$T/early.out" || { cat "$T/early.out"; fail "no coverage report"; }
grep -q "^next: turn the camera so the screen appears toward the" "$T/early.out" || fail "no advice for the next position"
[ -s "$T/cov.png" ] || fail "no coverage picture"
sed -n '/^coverage after/,/^next:/p' "$T/early.out"
[ "$n1" -eq 6 ] || fail "resume after an early stop: $n1 frames, expected 6"
grep -q "position 0 has no stripes frame" "$T/early.out" || fail "early resume: not reported"
[ "$(grep -c '^frame position=0 ' "$T/early/session.txt")" -eq 6 ] || fail "early resume: position 0 not taken again"
mkdir "$T/none"
set +e
cap --display fb:/dev/fb0 --positions 1 --resume -o "$T/none" < /dev/null > /dev/null 2> "$T/none.err"; rc=$?
set -e
[ "$rc" -eq 1 ] && grep -q "nothing to resume" "$T/none.err" || { cat "$T/none.err"; fail "resume of an empty folder: exit $rc"; }
echo "ok resume after a stop in the first position: position 0 taken again, $n1 frames"

# 5. Ctrl-C mid-session (unattended --interval rig): exit 1, session valid.
# (under an emulator on a loaded machine a pattern can take longer than the default
# --timeout: $SLOW; the wait for position 0 is bounded by the clock, not by a count of polls)
env EIGCAL_FAKECAM_LENS=$LENS "$PRE" $RUN "$BIN/eigcal-capture" --display fb:/dev/fb0 $SLOW \
    --warmup 0.2 --positions 20 --interval 0 --period 100 --no-feedback -o "$T/int" \
    < /dev/null > "$T/int.out" 2> "$T/int.err" &
pid=$!
until_s=$(( $(date +%s) + TMO ))
while [ "$(date +%s)" -lt "$until_s" ] && ! grep -q "^position 0: [0-9]* frames saved" "$T/int.out" 2>/dev/null; do
    sleep 0.1
done
grep -q "^position 0: [0-9]* frames saved" "$T/int.out" ||
    { kill -KILL "$pid" 2>/dev/null; cat "$T/int.out" "$T/int.err"; fail "Ctrl-C: position 0 not saved within $TMO s"; }
kill -INT "$pid" 2>/dev/null || { cat "$T/int.out" "$T/int.err"; fail "Ctrl-C: the capture had already ended"; }
set +e
wait "$pid"; rc=$?
set -e
[ "$rc" -eq 1 ] || fail "Ctrl-C: exit $rc, expected 1"
grep -q "interrupted" "$T/int.err" || fail "no interruption message"
n=$(check_session "$T/int")
[ "$n" -ge 6 ] || fail "Ctrl-C: only $n frames"
echo "ok Ctrl-C: $n frames kept"

# 6. A full disk (a 600 KB tmpfs; needs root, skipped otherwise): exit 1, the frames
# written so far listed, nothing partial.
if [ "$(id -u)" = 0 ] && mkdir -p "$T/small" && mount -t tmpfs -o size=600k tmpfs "$T/small" 2>/dev/null; then
    set +e
    enters 1 | cap --display fb:/dev/fb0 --positions 1 --period 100 --no-feedback \
        -o "$T/small/s" > /dev/null 2> "$T/full.err"; rc=$?
    set -e
    n=$(check_session "$T/small/s")
    umount "$T/small"
    [ "$rc" -eq 1 ] || fail "full disk: exit $rc, expected 1"
    grep -q "eigcal-capture: error: .*disk full" "$T/full.err" || fail "unclear full-disk message"
    [ "$n" -ge 1 ] && [ "$n" -lt 6 ] || fail "full disk: $n frames listed"
    echo "ok full disk: $n frames kept"
else
    echo "skipped the full-disk check (needs root to mount a small tmpfs)"
fi

# 7. --display none writes the patterns once and asks for each; a session already there is
# refused; usage errors exit 2; --help exits 0.
set +e
enters 4 | cap --display none --screen 640x360 --positions 1 --angles 0,90 --timeout $PATTERN_TMO \
    --no-feedback -o "$T/none" > "$T/none.out" 2>&1; rc=$?
set -e
for p in white black a000 a090; do
    [ -s "$T/none/patterns/$p.png" ] || fail "display none: patterns/$p.png not written"
done
grep -q "^show .*patterns/white.png (white) full screen, then press Enter" "$T/none.out" ||
    fail "display none: no prompt"
set +e
enters 1 | cap --display fb:/dev/fb0 --positions 1 -o "$T/s1" > /dev/null 2> "$T/e1.txt"; rc1=$?
$RUN "$BIN/eigcal-capture" --display fb:/dev/fb0 > /dev/null 2> "$T/e2.txt"; rc2=$?
$RUN "$BIN/eigcal-capture" --display vga -o "$T/x" > /dev/null 2> "$T/e3.txt"; rc3=$?
$RUN "$BIN/eigcal-capture" --help > "$T/help.txt"; rc4=$?
set -e
[ "$rc1" -eq 2 ] && grep -q "already holds a session.*--resume" "$T/e1.txt" || fail "existing session not refused ($rc1)"
[ "$rc2" -eq 2 ] && grep -q "eigcal-capture: error: no session folder" "$T/e2.txt" || fail "missing -o: exit $rc2"
[ "$rc3" -eq 2 ] || fail "bad --display: exit $rc3"
[ "$rc4" -eq 0 ] && grep -q "^Usage: eigcal-capture" "$T/help.txt" || fail "--help"
[ "$(check_session "$T/s1")" -eq $((6 * NPOS)) ] || fail "refused run touched the session"
echo "ok display none, usage"

# 8. The session folder is checked before any device is opened: a read-only folder (a
# read-only mount as root, else a folder without write permission) gets a clear message and
# no warm-up; a camera that cannot be opened leaves no session folder behind.
mkdir "$T/ro"
if [ "$(id -u)" = 0 ]; then mount -t tmpfs -o ro,size=64k tmpfs "$T/ro"; else chmod 0555 "$T/ro"; fi
set +e
enters 1 | cap --display fb:/dev/fb0 --positions 1 -o "$T/ro/s" > "$T/ro.out" 2> "$T/ro.err"; rc1=$?
enters 1 | $RUN "$BIN/eigcal-capture" --display none --device "$T/no-such-camera" -o "$T/nocam" \
    > /dev/null 2> "$T/nocam.err"; rc2=$?
set -e
if [ "$(id -u)" = 0 ]; then umount "$T/ro"; else chmod 0755 "$T/ro"; fi
[ "$rc1" -eq 1 ] && grep -q "eigcal-capture: error: cannot create the session folder $T/ro/s: $T/ro is" "$T/ro.err" ||
    { cat "$T/ro.err"; fail "read-only folder: exit $rc1"; }
grep -q "disk full" "$T/ro.err" && fail "read-only folder reported as a full disk"
grep -q "^camera:" "$T/ro.out" && fail "read-only folder: the camera was opened first"
[ "$rc2" -eq 1 ] && grep -q "eigcal-capture: error: .*no-such-camera" "$T/nocam.err" || { cat "$T/nocam.err"; fail "missing camera: exit $rc2"; }
[ -e "$T/nocam" ] && fail "missing camera: a session folder was left behind"
echo "ok read-only folder, missing camera"
echo "all capture checks passed in $(( $(date +%s) - start )) s"
