#!/bin/sh
# eigcal-test: serial (the fake camera and the fake card run on the wall clock)
# End to end: eigcal-capture --display drm: against a fake DRM/KMS card (tests/shim/fakedrm.c)
# filmed by the fake camera (tests/shim/fakecam.c) through its virtual fisheye. A closed loop
# (capture -> calibrate recovers the lens, as through fbdev in capture.sh, with the console's
# picture restored at exit and a connector given by name), then the failures: no such
# device, another DRM master, no connected connector, a connector that does not exist, a
# disconnected one, and master lost during the run (the unfinished position is removed).
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir capture-drm
e2e_fake_devices
export EIGCAL_FAKECAM_FPS=60
cap() { LD_PRELOAD="$SHIM" timeout 60 "$BIN/eigcal-capture" --warmup 0.2 --period 100 --no-feedback "$@"; }
start=$(date +%s)

# 1. The closed loop: 6 positions of 4 stripe angles (EIGCAL_QUICK: 3 positions of 2, as
# few as still calibrate within the tolerances).
angles=0,45,90,135 NPOS=6
[ -n "${EIGCAL_QUICK:-}" ] && angles=0,90 NPOS=3
nang=$(echo "$angles" | tr ',' '\n' | wc -l)
enters $NPOS | EIGCAL_FAKEDRM_STATE="$T/state1" cap --display drm:/dev/dri/card0 --positions $NPOS \
    --angles "$angles" -o "$T/s1" > "$T/out1" 2> "$T/err1" || { cat "$T/out1" "$T/err1"; fail "drm capture failed"; }
grep -q "^screen: /dev/dri/card0 connector HDMI-A-1 (id 31), 800x480 at 60 Hz" "$T/out1" || { cat "$T/out1"; fail "screen not described"; }
n=$(check_session "$T/s1")
[ "$n" -eq $((NPOS * (2 + nang))) ] || fail "expected $((NPOS * (2 + nang))) frames, got $n"
grep -q "display-to-camera latency: [0-9]* ms" "$T/out1" || fail "no latency report"
# every pattern was a flip; at exit the console's framebuffer (99) is back on the CRTC and
# master dropped
flips=$(sed -n 's/.*flips=\([0-9]*\).*/\1/p' "$T/state1")
[ "$flips" -ge $((NPOS * (3 + 2 * nang))) ] || fail "only $flips page flips"
grep -q "^crtc_fb=99 .*master=0 lost=0" "$T/state1" || { cat "$T/state1"; fail "previous CRTC not restored"; }
echo "drm capture: $n frames, $flips flips, $(( $(date +%s) - start )) s"
check_fake_lens "$T/s1" "$T/calib1.json"

# 2. A connector by name (and by id) in a 1024x600 mode.
enters 1 | EIGCAL_FAKEDRM_MODE=1024x600 cap --display drm:/dev/dri/card0:HDMI-A-1 --positions 1 \
    --angles 0 -o "$T/s2" > "$T/out2" 2>&1 || { cat "$T/out2"; fail "named connector"; }
grep -q "^screen: .*HDMI-A-1 (id 31), 1024x600" "$T/out2" || fail "mode or connector not reported"
[ "$(check_session "$T/s2")" -eq 3 ] || fail "named connector: expected 3 frames"
echo "ok connector by name, 1024x600"

# 3. Failures before the run: exit 1, one clear message, no session folder.
refuse() { # NAME EXPECTED_MESSAGE DISPLAY ENV...
    name=$1; want=$2; disp=$3; shift 3
    set +e
    enters 1 | env "$@" LD_PRELOAD="$SHIM" timeout 60 "$BIN/eigcal-capture" --display "$disp" \
        --positions 1 -o "$T/$name" > /dev/null 2> "$T/$name.err"; rc=$?
    set -e
    [ "$rc" -eq 1 ] || { cat "$T/$name.err"; fail "$name: exit $rc, expected 1"; }
    grep -q "^eigcal-capture: error: $want" "$T/$name.err" || { cat "$T/$name.err"; fail "$name: unclear message"; }
    [ -e "$T/$name" ] && fail "$name: a session folder was left behind"
    echo "ok $name: $(head -n 1 "$T/$name.err")"
}
refuse nodev "no DRM device /dev/dri/card7 (ls /dev/dri" drm:/dev/dri/card7
refuse busy "cannot become DRM master of /dev/dri/card0 (.*another program (a compositor" \
    drm:/dev/dri/card0 EIGCAL_FAKEDRM_MASTER=busy
refuse unplugged "no screen is connected to /dev/dri/card0 (connectors: HDMI-A-1 (id 31, disconnected), DP-1 (id 33, disconnected)); plug one" \
    drm:/dev/dri/card0 EIGCAL_FAKEDRM_CONNECTED=0
refuse noconn "/dev/dri/card0 has no connector 'HDMI-A-2'; it has: HDMI-A-1 (id 31, connected), DP-1" \
    drm:/dev/dri/card0:HDMI-A-2
refuse disconnected "connector DP-1 of /dev/dri/card0 is disconnected" drm:/dev/dri/card0:33

# 4. Master lost in position 1 (after 16 flips; position 0 takes 11): exit 1, what to do, and
# the session holds position 0 only (position 1's frames removed); lost in position 0: no
# session at all.
set +e
enters 3 | EIGCAL_FAKEDRM_LOSE_MASTER_AFTER=16 cap --display drm:/dev/dri/card0 --positions 3 \
    --angles 0,90 -o "$T/lost" > /dev/null 2> "$T/lost.err"; rc=$?
enters 3 | EIGCAL_FAKEDRM_LOSE_MASTER_AFTER=5 cap --display drm:/dev/dri/card0 --positions 3 \
    --angles 0,90 -o "$T/lost0" > /dev/null 2> "$T/lost0.err"; rc0=$?
set -e
[ "$rc" -eq 1 ] && [ "$rc0" -eq 1 ] || { cat "$T/lost.err" "$T/lost0.err"; fail "lost master: exit $rc/$rc0, expected 1"; }
grep -q "^eigcal-capture: error: /dev/dri/card0: another program took over the screen (it became DRM master.*run again (with --resume" "$T/lost.err" ||
    { cat "$T/lost.err"; fail "lost master: unclear message"; }
grep -q "position 1 was not finished: its [0-9]* frames were removed" "$T/lost.err" || fail "lost master: partial position kept"
[ "$(check_session "$T/lost")" -eq 4 ] || fail "lost master: expected position 0's 4 frames"
grep -q "position=1" "$T/lost/session.txt" && fail "lost master: position 1 listed"
[ "$(ls "$T/lost" | grep -c '^p001_')" -eq 0 ] || fail "lost master: position 1's files left"
[ -e "$T/lost0" ] && fail "lost master in position 0: a session folder was left"
"$BIN/eigcal-extract" "$T/lost" -o "$T/lost.lines" > /dev/null || fail "the kept session does not extract"
echo "ok lost master: position 0 kept, position 1 removed; in position 0 nothing kept"
echo "all drm capture checks passed in $(( $(date +%s) - start )) s"
