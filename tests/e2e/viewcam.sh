#!/bin/sh
# End to end: the cameras of rectified views (--camera-out of eigcal-lut and eigcal-rectify,
# host/calib/viewcam.h). cv2.FileStorage reads them; rays through K and R, projected by the
# calibration, land where eigcal-lut's float tables map the pixels; cv2.projectPoints and
# cv2.fisheye.initUndistortRectifyMap agree (tests/e2e/viewcam_check.py); the ROS file matches;
# the panoramas' parameters reproduce their tables; eigcal-rectify writes the same files as
# eigcal-lut; cx, cy and f are printed; bad combinations are usage errors.
set -eu
. "$(dirname "$0")/lib.sh"
PY=/usr/bin/python3
export PYTHONDONTWRITEBYTECODE=1
HERE=$(dirname "$0")
ROOT=$(cd "$HERE/../.." && pwd)
e2e_tmpdir viewcam
export EIGCAL_LIB="$ROOT/$BUILD/lib"
case "$BUILD" in /*) EIGCAL_LIB="$BUILD/lib" ;; esac
PYENV=
if nm -D "$EIGCAL_LIB/libeigcal.so" 2>/dev/null | grep -q ' U __asan_'; then
    PYENV="LD_PRELOAD=$(${CC:-cc} -print-file-name=libasan.so):$(${CC:-cc} -print-file-name=libubsan.so) ASAN_OPTIONS=detect_leaks=0"
fi

cat > "$T/calib.json" <<'JSON'
{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},
 "model":{"projection":"stereographic","f0":300,"u0":640.5,"v0":399.25,"f":330,"a":[-0.01,0.002]},
 "coverage":{"theta_min_deg":1.0,"theta_max_deg":97.0}}
JSON

# 1. tables and cameras
"$BIN/eigcal-lut" "$T/calib.json" --view front,left,up --format float --size 96x64 --fov 100 \
    --camera-out "$T/cam.yaml" -o "$T/lut.h" > "$T/lut.txt" || fail "eigcal-lut --camera-out"
for v in front left up; do [ -f "$T/cam_$v.yaml" ] || fail "no cam_$v.yaml"; done
[ ! -e "$T/cam.yaml" ] || fail "several views wrote the unsuffixed name too"
grep -q "^view left: perspective 96x64, f 40.28 px, cx 47.50, cy 31.50" "$T/lut.txt" \
    || fail "eigcal-lut does not print f, cx, cy: $(head -n 1 "$T/lut.txt")"
"$BIN/eigcal-lut" "$T/calib.json" --view front,left,up --format float --size 96x64 --fov 100 \
    --camera-out "$T/ros.yaml" --camera-format ros -o "$T/lut2.h" > /dev/null \
    || fail "eigcal-lut --camera-format ros"
"$BIN/eigcal-lut" "$T/calib.json" --projection cylindrical --fov 200 --size 120x50 \
    --format float --name cyl --camera-out "$T/cyl.yaml" -o "$T/cyl.h" > /dev/null
"$BIN/eigcal-lut" "$T/calib.json" --projection equirect --fov 220 --size 120x60 --pitch 20 \
    --format float --name eq --camera-out "$T/eq.yaml" -o "$T/eq.h" > /dev/null
# the equirect one is one rotated view: its table is named "rotated"
sed -i 's/eq_rotated_map_u/eq_front_map_u/' "$T/eq.h"
"$BIN/eigcal-export" "$T/calib.json" --format opencv -o "$T/kb.yaml" > /dev/null

# 2. the checks against the tables and OpenCV
env $PYENV "$PY" "$HERE/viewcam_check.py" "$T" || fail "viewcam_check.py"

# 3. eigcal-rectify writes the same cameras and prints f, cx, cy
"$PY" -c "import numpy, cv2; cv2.imwrite('$T/in.png', (numpy.indices((800, 1280)).sum(0) % 251).astype(numpy.uint8))"
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in.png" "$T/r.png" --view front,left,up --size 96x64 \
    --fov 100 --camera-out "$T/rc.yaml" > "$T/r.txt" || fail "eigcal-rectify --camera-out"
for v in front left up; do
    cmp -s "$T/rc_$v.yaml" "$T/cam_$v.yaml" || fail "rectify and lut cameras differ ($v)"
done
grep -q "r_left.png: view left, perspective 96x64, focal 40.28 px, cx 47.50, cy 31.50" "$T/r.txt" \
    || fail "eigcal-rectify does not print f, cx, cy: $(cat "$T/r.txt")"

# 4. usage errors and all-or-nothing
set +e
"$BIN/eigcal-lut" "$T/calib.json" --projection equirect --camera-out "$T/x.yaml" \
    --camera-format ros -o "$T/x.h" 2> "$T/err"; rc=$?
[ "$rc" -eq 2 ] && grep -q "perspective views only" "$T/err" || fail "ros panorama: exit $rc"
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in.png" "$T/x.png" --camera-format ros 2> "$T/err"; rc=$?
[ "$rc" -eq 2 ] || fail "--camera-format without --camera-out: exit $rc"
"$BIN/eigcal-lut" "$T/calib.json" --camera-format yaml --camera-out "$T/x.yaml" -o "$T/x.h" \
    2> /dev/null; rc=$?
[ "$rc" -eq 2 ] || fail "bad --camera-format: exit $rc"
"$BIN/eigcal-lut" "$T/calib.json" --camera-out - -o "$T/x.h" > /dev/null 2> "$T/err"; rc=$?
[ "$rc" -eq 2 ] && grep -q "not stdout" "$T/err" && [ ! -e "$T/x.h" ] || fail "--camera-out -: exit $rc"
"$BIN/eigcal-lut" "$T/calib.json" --view front,left --camera-out "$T/nodir/c.yaml" \
    -o "$T/y.h" > /dev/null 2>&1; rc=$?
[ "$rc" -eq 1 ] && [ ! -e "$T/y.h" ] || fail "unwritable --camera-out: exit $rc, or a header left"
mkdir "$T/z.png"
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in.png" "$T/z.png" --size 32x32 \
    --camera-out "$T/zc.yaml" > /dev/null 2>&1; rc=$?
[ "$rc" -eq 1 ] && [ ! -e "$T/zc.yaml" ] || fail "failed rectify left its camera file (exit $rc)"
set -e
[ -z "$(ls "$T" | grep tmp)" ] || fail "temporary files left: $(ls "$T")"
echo "viewcam: all checks passed"
