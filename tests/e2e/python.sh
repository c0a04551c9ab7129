#!/bin/sh
# End to end: the Python module python/eigcal.py (ctypes over build/lib) with Debian's
# python3, numpy and OpenCV. Its ctypes structs against the C layout (a C program prints
# sizeof and offsetof), project against an independent bisection of the README's lens
# equation, the project/unproject round trip over the valid field, the C reader's errors as
# Python exceptions (the same text eigcal-rectify prints), cv2.remap with remap_maps against
# eigcal-rectify's output of the same views, and the same answers without numpy (lists).
# The checks themselves are in tests/e2e/python_check.py.
set -eu
. "$(dirname "$0")/lib.sh"
CC=${CC:-cc}
PY=/usr/bin/python3
export PYTHONDONTWRITEBYTECODE=1  # no __pycache__ in the tree
HERE=$(dirname "$0")
ROOT=$(cd "$HERE/../.." && pwd)
e2e_tmpdir python

[ -x "$PY" ] || fail "$PY not found (sh scripts/deps.sh installs python3)"
# the libraries of the build under test, whatever the tree holds
export EIGCAL_LIB="$ROOT/$BUILD/lib"
case "$BUILD" in /*) EIGCAL_LIB="$BUILD/lib" ;; esac
[ -f "$EIGCAL_LIB/libeigcal.so" ] && [ -f "$EIGCAL_LIB/libeigcal-files.so" ] \
    || fail "no shared libraries in $EIGCAL_LIB (run make all)"
# libraries built by `make sanitize` need the sanitizer runtimes loaded first into python3
# (and leak checks off: the interpreter keeps its memory at exit)
PYENV=
if nm -D "$EIGCAL_LIB/libeigcal.so" 2>/dev/null | grep -q ' U __asan_'; then
    PYENV="LD_PRELOAD=$($CC -print-file-name=libasan.so):$($CC -print-file-name=libubsan.so) ASAN_OPTIONS=detect_leaks=0"
fi
py() { env $PYENV "$PY" "$@"; }

# 1. the C side of the struct layouts
$CC -std=c99 -Iinclude -Isrc -D_POSIX_C_SOURCE=200809L -o "$T/layout" "$HERE/python_layout.c" \
    || fail "python_layout.c does not build"
"$T/layout" > "$T/layout.txt"

# 2. a textured fisheye image of the example lens, and eigcal-rectify's views of it
CAL=examples/stereo640_true.json
"$BIN/eigcal-synth" --lens "$CAL" --positions 1 --angles 45 --no-white-black --supersample 2 \
    --seed 3 -o "$T/session" > /dev/null
IMG="$T/session/p000_a045.png"
[ -f "$IMG" ] || fail "eigcal-synth wrote no $IMG"
# each line: NAME|rectify options|remap_maps keyword arguments (Python)
cat > "$T/views.txt" <<'VIEWS'
front|--fov 90|fov=90
left|--view left --size 400x300 --fov 100|view="left", size=(400, 300), fov=100
rot|--yaw 35 --pitch -20 --roll 12 --size 500x360 --focal 210|yaw=35, pitch=-20, roll=12, size=(500, 360), focal=210
up|--view up --fov 120|view="up", fov=120
cyl|--projection cylindrical --fov 220 --size 700x300|kind="cylindrical", fov=220, size=(700, 300)
VIEWS
while IFS='|' read -r name opts kw; do
    # shellcheck disable=SC2086
    "$BIN/eigcal-rectify" $opts --fill 7 "$CAL" "$IMG" "$T/rect_$name.png" > /dev/null \
        || fail "eigcal-rectify $opts failed"
done < "$T/views.txt"

# 3. bad files, and what eigcal-rectify says of them
printf '{"format": "eigcal-calibration", "image": {"width": 640,' > "$T/corrupt.json"
sed 's/"f": 148.0/"f": -148.0/' "$CAL" > "$T/bad_f.json"
grep -q '"f": -148.0' "$T/bad_f.json" || fail "could not make bad_f.json"
for bad in "$T/missing.json" "$T/corrupt.json" "$T/bad_f.json"; do
    set +e
    "$BIN/eigcal-rectify" "$bad" "$IMG" "$T/never.png" > /dev/null 2> "$T/$(basename "$bad").err"
    rc=$?
    set -e
    [ "$rc" -eq 1 ] || fail "eigcal-rectify $bad: exit $rc, expected 1"
done

# 4. without numpy: the same calls on lists, dumped for the numpy run to compare
py - "$ROOT/python" "$CAL" "$T/nonumpy.json" <<'NONUMPY' || fail "the no-numpy run failed"
import sys
sys.modules["numpy"] = None  # import numpy now raises ImportError
sys.path.insert(0, sys.argv[1])
import json, math
import eigcal
assert eigcal.HAVE_NUMPY is False and eigcal.numpy is None, "numpy was imported"
cal = eigcal.load(sys.argv[2])
rays = [(math.sin(t) * math.cos(3 * t), math.sin(t) * math.sin(3 * t), math.cos(t))
        for t in (0.02 * k for k in range(100))]
px = cal.project(rays)
assert isinstance(px, list) and all(isinstance(p, tuple) and len(p) == 2 for p in px)
one = cal.project((0.0, 0.0, 1.0))
assert one == (cal.u0, cal.v0), one
back = cal.unproject(px)
assert isinstance(back, list) and all(isinstance(r, tuple) and len(r) == 3 for r in back)
mx, my = cal.remap_maps(view="left", size=(64, 48), fov=100)
assert len(mx) == 48 and len(mx[0]) == 64 and isinstance(mx[0][0], float)
try:
    cal.project(rays, as_numpy=True)
    raise SystemExit("as_numpy=True without numpy did not raise")
except eigcal.EigcalError as e:
    assert "numpy" in str(e)
try:
    eigcal.load(sys.argv[2] + ".missing")
    raise SystemExit("a missing file did not raise")
except eigcal.EigcalError as e:
    assert "No such file" in str(e), str(e)
nan = lambda v: None if math.isnan(v) else v
json.dump({"rays": rays, "px": [[nan(v) for v in p] for p in px],
           "back": [[nan(v) for v in r] for r in back], "mx": mx, "my": my},
          open(sys.argv[3], "w"))
print("no numpy: %d rays, %d invalid, maps 64x48 as lists" % (len(rays),
      sum(1 for p in px if math.isnan(p[0]))))
NONUMPY

# 5. library lookup: EIGCAL_LIB first, then the tree beside the module, then the system; a
# clear error otherwise
lookup='import sys; sys.path.insert(0, sys.argv[1]); import eigcal
try:
    print("found", *eigcal.library_paths())
    eigcal.load(sys.argv[2])
except eigcal.EigcalError as e:
    print("error", e)'
out=$(py -c "$lookup" "$ROOT/python" "$CAL")
[ "$out" = "found $EIGCAL_LIB/libeigcal.so $EIGCAL_LIB/libeigcal-files.so" ] \
    || fail "EIGCAL_LIB=$EIGCAL_LIB not used: $out"
mkdir "$T/empty"
out=$(EIGCAL_LIB="$T/empty" py -c "$lookup" "$ROOT/python" "$CAL")
case "$out" in "error EIGCAL_LIB=$T/empty holds no libeigcal.so"*"make"*) ;;
    *) fail "a bad EIGCAL_LIB: $out" ;; esac
if [ -f "$ROOT/build/lib/libeigcal.so" ]; then
    out=$(env -u EIGCAL_LIB $PYENV "$PY" -c "$lookup" "$ROOT/python" "$CAL")
    [ "$out" = "found $ROOT/build/lib/libeigcal.so $ROOT/build/lib/libeigcal-files.so" ] \
        || fail "the tree's build/lib not found: $out"
fi
mkdir -p "$T/alone/python"
cp "$ROOT/python/eigcal.py" "$T/alone/python/"
if ! "$PY" -c 'import ctypes.util, sys; sys.exit(ctypes.util.find_library("eigcal") is not None)'; then
    echo "libeigcal is installed on the system: the not-found message is not tested"
else
    out=$(env -u EIGCAL_LIB $PYENV "$PY" -c "$lookup" "$T/alone/python" "$CAL")
    case "$out" in "error cannot find libeigcal.so"*"run \`make\`"*) ;;
        *) fail "no library anywhere: $out" ;; esac
    echo "lookup: $out"
fi

# 6. everything else, with numpy and cv2
py "$HERE/python_check.py" "$ROOT/python" "$CAL" "$T" "$IMG" || fail "python_check.py failed"
echo "python: ok"
