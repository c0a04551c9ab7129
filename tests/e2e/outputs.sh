#!/bin/sh
# End to end: the tools' outputs (issue 11, section 3). -o - writes text to stdout
# (eigcal-export, eigcal-lut headers, eigcal-calibrate JSON) with the messages on stderr;
# the ROS export's --balance gives the P of cv2.fisheye.estimateNewCameraMatrixForUndistortRectify
# and --view-fov the P of that field of view; eigcal-rectify writes JPEG for .jpg/.jpeg
# (--quality), refuses other names, and writes 8 bits for a 16-bit PNG as its help says;
# eigcal-lut headers hold no absolute path or host name and are the same bytes from any folder.
set -eu
. "$(dirname "$0")/lib.sh"
PY=/usr/bin/python3
export PYTHONDONTWRITEBYTECODE=1
e2e_tmpdir outputs
BIN=$(cd "$BIN" && pwd)

expect() { # expect RC CMD...: run CMD, its exit status must be RC (stderr in $T/err)
    want=$1; shift
    set +e; "$@" > "$T/out" 2> "$T/err"; got=$?; set -e
    [ "$got" -eq "$want" ] || fail "$* exited $got, expected $want: $(cat "$T/err")"
}

cat > "$T/calib.json" <<'JSON'
{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},
 "model":{"projection":"stereographic","f0":300,"u0":640.5,"v0":399.25,"f":330,"a":[-0.01,0.002]},
 "coverage":{"theta_min_deg":1.0,"theta_max_deg":97.0}}
JSON
cat > "$T/narrow.json" <<'JSON'
{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},
 "model":{"projection":"equidistant","f0":300,"u0":652.0,"v0":391.5,"f":520,"a":[0.004]},
 "coverage":{"theta_min_deg":1.0,"theta_max_deg":80.0}}
JSON

# 1. ROS --balance against OpenCV, --view-fov, and their errors
for c in calib narrow; do
    for b in 0 0.25 0.5 1; do
        "$BIN/eigcal-export" "$T/$c.json" --format ros --balance $b -o "$T/${c}_b$b.yaml" \
            > /dev/null 2> "$T/${c}_b$b.err" || fail "--balance $b ($c)"
    done
done
# the first lens's left and right edge midpoints are beyond theta_d = pi/2, which OpenCV clamps
grep -q "warning: --balance: 2 of the 4 image edge midpoints lie beyond theta_d = pi/2" "$T/calib_b0.err" \
    || fail "no clamp warning: $(cat "$T/calib_b0.err")"
[ ! -s "$T/narrow_b0.err" ] || fail "a warning for the narrow lens: $(cat "$T/narrow_b0.err")"
"$PY" - "$T" <<'PY' || fail "--balance differs from cv2.fisheye.estimateNewCameraMatrixForUndistortRectify"
import sys, numpy as np, cv2, yaml
T, worst = sys.argv[1], 0.0
for c in ("calib", "narrow"):
    for b in ("0", "0.25", "0.5", "1"):
        d = yaml.safe_load(open("%s/%s_b%s.yaml" % (T, c, b)))
        K = np.reshape(d["K"], (3, 3)); D = np.array(d["D"], float).reshape(4, 1)
        P = np.reshape(d["P"], (3, 4))
        ref = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
            K, D, (d["width"], d["height"]), np.eye(3), balance=float(b))
        assert not P[:, 3].any() and P[2, 2] == 1.0 and P[0, 1] == 0.0
        e = max(abs(P[0, 0] - ref[0, 0]), abs(P[1, 1] - ref[1, 1]), abs(P[0, 2] - ref[0, 2]),
                abs(P[1, 2] - ref[1, 2]))
        worst = max(worst, e)
        assert e < 1e-3, (c, b, P[:, :3], ref, e)
    f0 = yaml.safe_load(open("%s/%s_b0.yaml" % (T, c)))["P"][0]
    f1 = yaml.safe_load(open("%s/%s_b1.yaml" % (T, c)))["P"][0]
    assert f1 < f0, "balance 1 must zoom out (%g, %g)" % (f0, f1)
print("outputs: --balance P vs cv2.fisheye.estimateNewCameraMatrixForUndistortRectify: max %.2g px" % worst)
PY
"$BIN/eigcal-export" "$T/calib.json" --format ros --view-fov 100 -o "$T/fov.yaml" > /dev/null
grep -q "^P: \[ 537.02376395345.*, 0.0, 639.5, 0.0, 0.0, 537.02376395345.*, 399.5, 0.0, 0.0, 0.0, 1.0, 0.0 \]$" "$T/fov.yaml" \
    || fail "--view-fov 100: $(grep '^P:' "$T/fov.yaml")"
grep -q "^P: \[ 330" "$T/calib_b0.yaml" && fail "--balance left P = [K|0]"
"$BIN/eigcal-export" "$T/calib.json" --format ros -o "$T/plain.yaml" > /dev/null
"$PY" -c "import yaml,sys; d=yaml.safe_load(open(sys.argv[1])); assert d['P'] == d['K'][:3]+[0.0]+d['K'][3:6]+[0.0]+d['K'][6:]+[0.0]" "$T/plain.yaml" \
    || fail "without --balance P is not [K | 0]"
expect 2 "$BIN/eigcal-export" "$T/calib.json" --format opencv --balance 0.5 -o "$T/x.yaml"
grep -q "for --format ros only" "$T/err" || fail "--balance with opencv: $(cat "$T/err")"
expect 2 "$BIN/eigcal-export" "$T/calib.json" --format mrcal --view-fov 90 -o "$T/x.yaml"
expect 2 "$BIN/eigcal-export" "$T/calib.json" --format ros --balance 1.5 -o "$T/x.yaml"
expect 2 "$BIN/eigcal-export" "$T/calib.json" --format ros --view-fov 180 -o "$T/x.yaml"
expect 2 "$BIN/eigcal-export" "$T/calib.json" --format ros --balance 0 --view-fov 90 -o "$T/x.yaml"
# an equisolid lens (r(90 deg) < fx pi/2) whose edge midpoints lie beyond 90 degrees: OpenCV
# cannot undistort them, the balance has no meaning there
sed 's/"stereographic"/"equisolid"/; s/"f":330/"f":300/' "$T/calib.json" > "$T/wide.json"
expect 1 "$BIN/eigcal-export" "$T/wide.json" --format ros --balance 0.5 -o "$T/x.yaml"
grep -q "beyond 90 degrees.*--view-fov" "$T/err" || fail "wide --balance: $(cat "$T/err")"
[ ! -e "$T/x.yaml" ] || fail "a refused export left a file"

# 2. -o - : the same bytes on stdout, the messages on stderr
for f in opencv ros omnidir mrcal; do
    "$BIN/eigcal-export" "$T/calib.json" --format $f -o "$T/e.$f" > "$T/msg"
    "$BIN/eigcal-export" "$T/calib.json" --format $f -o - > "$T/s.$f" 2> "$T/msg2"
    cmp -s "$T/e.$f" "$T/s.$f" || fail "export --format $f -o - differs from the file"
    grep -q "^wrote" "$T/msg2" || fail "export -o -: no report on stderr ($f)"
done
cd "$T"
"$BIN/eigcal-lut" calib.json --format float --size 64x48 -o lut.h > /dev/null
"$BIN/eigcal-lut" calib.json --format float --size 64x48 -o - > s.h 2> msg
cd - > /dev/null
[ "$(grep -v '^ \* command:' "$T/lut.h")" = "$(grep -v '^ \* command:' "$T/s.h")" ] \
    || fail "eigcal-lut -o - differs from the file"
grep -q "^wrote - (C header" "$T/msg" || fail "eigcal-lut -o -: messages not on stderr"
expect 2 "$BIN/eigcal-lut" "$T/calib.json" --binary -o -
"$BIN/eigcal-calibrate" examples/stereo640_noisy.lines -o "$T/c.json" --quiet --no-resample 2> /dev/null
"$BIN/eigcal-calibrate" examples/stereo640_noisy.lines -o - --quiet --no-resample > "$T/cs.json" 2> /dev/null
"$PY" -c "import json,sys; a,b=(json.load(open(p)) for p in sys.argv[1:]); assert a['model']==b['model'] and a['fit']==b['fit']" \
    "$T/c.json" "$T/cs.json" || fail "eigcal-calibrate -o - differs from the file"
[ ! -e ./- ] || fail "a file named - was written"

# 3. eigcal-rectify: JPEG, refused names, 16-bit input
"$PY" - "$T" <<'PY'
import sys, numpy as np, cv2
T = sys.argv[1]
y, x = np.indices((800, 1280))
g = (127.5 + 120 * np.sin(x / 23.0) * np.cos(y / 31.0))
cv2.imwrite(T + "/in8.png", np.round(g).astype(np.uint8))
cv2.imwrite(T + "/in16.png", np.round(g * 257).astype(np.uint16))
cv2.imwrite(T + "/rgb.png", np.dstack([np.round(g), 255 - np.round(g), np.round(g) * 0 + 80]).astype(np.uint8))
PY
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in8.png" "$T/v.png" --size 320x240 > /dev/null
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in8.png" "$T/v.jpg" --size 320x240 --quality 95 > /dev/null
"$BIN/eigcal-rectify" "$T/calib.json" "$T/rgb.png" "$T/c.JPEG" --size 320x240 --view front,left > /dev/null
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in16.png" "$T/v16.png" --size 320x240 > /dev/null
[ -f "$T/c_front.JPEG" ] && [ -f "$T/c_left.JPEG" ] || fail "multi-view JPEG names: $(ls "$T")"
"$PY" - "$T" <<'PY' || fail "JPEG or 16-bit output"
import sys, numpy as np, cv2
T = sys.argv[1]
assert open(T + "/v.jpg", "rb").read(3) == b"\xff\xd8\xff", "not a JPEG file"
p = cv2.imread(T + "/v.png", cv2.IMREAD_UNCHANGED); j = cv2.imread(T + "/v.jpg", cv2.IMREAD_UNCHANGED)
assert j is not None and j.shape == p.shape and j.ndim == 2, "JPEG is not the grey view"
e = np.abs(j.astype(float) - p).mean()
assert e < 2.0, "JPEG at quality 95 is %.2f grey levels from the PNG" % e
c = cv2.imread(T + "/c_front.JPEG", cv2.IMREAD_UNCHANGED)
assert c.ndim == 3 and c.shape[2] == 3, "colour JPEG"
s = cv2.imread(T + "/v16.png", cv2.IMREAD_UNCHANGED)
assert s.dtype == np.uint8, "16-bit input: output is %s, the help says 8 bits" % s.dtype
assert np.abs(s.astype(int) - p).max() <= 1, "16-bit input reduced differently from 8-bit"
print("outputs: JPEG q95 vs PNG: mean %.3f grey levels" % e)
PY
"$BIN/eigcal-rectify" --help | grep -q "16-bit PNGs are reduced to 8 bits" || fail "the help does not say 8 bits"
expect 2 "$BIN/eigcal-rectify" "$T/calib.json" "$T/in8.png" "$T/v.bmp"
grep -q "must end in .png, .jpg or .jpeg" "$T/err" || fail "unknown extension: $(cat "$T/err")"
expect 2 "$BIN/eigcal-rectify" "$T/calib.json" "$T/in8.png" "$T/v"
expect 2 "$BIN/eigcal-rectify" "$T/calib.json" "$T/in8.png" "$T/v2.png" --quality 80
expect 2 "$BIN/eigcal-rectify" "$T/calib.json" "$T/in8.png" "$T/v2.jpg" --quality 0
[ ! -e "$T/v.bmp" ] && [ ! -e "$T/v2.jpg" ] || fail "a refused output was written"
# the input's size and the memory budget are checked from its header, before decoding: a
# PNG whose header says 8000x6000 (and one row follows) is refused for its size, one of
# the calibrated size with one row for the budget, neither as a truncated file
$PY - "$T" <<'PY'
import struct, sys, zlib
def chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
def header_only(path, w, h):  # the header and the first row's data only
    row = zlib.compress(bytes(w + 1))
    open(path, "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) + chunk(b"IDAT", row))
header_only(sys.argv[1] + "/huge.png", 8000, 6000)
header_only(sys.argv[1] + "/hollow.png", 1280, 800)
PY
expect 1 "$BIN/eigcal-rectify" "$T/calib.json" "$T/huge.png" "$T/h.png"
grep -q "huge.png is 8000x6000 but .*calibrated for 1280x800" "$T/err" || fail "wrong size not found from the header: $(cat "$T/err")"
expect 1 "$BIN/eigcal-rectify" "$T/calib.json" "$T/hollow.png" "$T/h.png" --max-bytes 1000000
grep -q "more than the memory budget of 1000000 bytes" "$T/err" || fail "budget not checked before decoding: $(cat "$T/err")"
expect 1 "$BIN/eigcal-rectify" "$T/calib.json" "$T/hollow.png" "$T/h.png"
grep -q "truncated PNG\|corrupt PNG" "$T/err" || fail "a PNG without pixels: $(cat "$T/err")"
[ ! -e "$T/h.png" ] || fail "a refused input left an output"


# 4. reproducible headers: two folders, relative and absolute paths, the same bytes
mkdir -p "$T/a" "$T/deep/er/b"
cp "$T/calib.json" "$T/a/calib.json"; cp "$T/calib.json" "$T/deep/er/b/calib.json"
(cd "$T/a" && "$BIN/eigcal-lut" calib.json --view front,left --format float --size 48x32 -o lut.h > /dev/null)
(cd "$T/deep" && "$BIN/eigcal-lut" "$T/deep/er/b/calib.json" --view front,left --format float --size 48x32 \
    -o "$T/deep/er/b/lut.h" > /dev/null)
cmp -s "$T/a/lut.h" "$T/deep/er/b/lut.h" || fail "headers from two folders differ: $(diff "$T/a/lut.h" "$T/deep/er/b/lut.h" | head -n 4)"
! grep -q "$T\|/tmp\|/home\|/work\|$(hostname)" "$T/deep/er/b/lut.h" || fail "a path or host name in the header"
echo "outputs: all checks passed"
