#!/bin/sh
# End to end: tables that would be wrong are masked or refused (issue 9, section 4).
# - near the lens limit (equidistant lens whose range ends inside the sensor, cylindrical
#   260-degree view) and along a DW100 view's clamped edge, no pixel a pack marks valid is
#   more than --max-error from the exact model (checked by a C program over every pixel);
# - --mask none refuses a table it cannot make right; so does a multi-view run whose second
#   view fails, leaving no file;
# - device limits (DW100, TI LDC), the --max-bytes budget, absurd models: exit 1, a message
#   naming the value and the limit, no file;
# - TI LDC headers: 16-byte aligned arrays under three compiler modes, zero row padding;
# - a calibration path with "*/" and a newline gives a header that compiles and holds no
#   absolute path;
# - eigcal-rectify: multi-view output all or nothing, and its --max-bytes.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir lr
e2e_cflags

# expect RC CMD...: run CMD with stderr to $T/err, require exit status RC
expect() {
    want=$1
    shift
    set +e
    "$@" > "$T/out" 2> "$T/err"
    got=$?
    set -e
    [ "$got" = "$want" ] || { cat "$T/err" >&2; fail "exit $got, expected $want: $*"; }
}

cat > "$T/eq.json" <<'EOF'
{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},
 "model":{"projection":"equidistant","f0":150,"u0":640,"v0":400,"f":260,"a":[-0.02]}}
EOF
cat > "$T/st.json" <<'EOF'
{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},
 "model":{"projection":"stereographic","f0":150,"u0":640,"v0":400,"f":300,"a":[]}}
EOF

# The oracle: open a pack, and at every pixel it marks valid compare the decoded point with
# the exact map of the model given on the command line; print the max and the count.
cat > "$T/oracle.c" <<'EOF'
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "eigcal/remap.h"
int main(int argc, char **argv)
{
    struct eigcal_model m;
    struct eigcal_view_bounds b;
    struct eigcal_remap_table t;
    struct eigcal_view v;
    double mx = 0.0, tol;
    long n = 0, over = 0, size;
    unsigned char *pack;
    FILE *f;
    int x, y, valid;
    if (argc != 7) return 2;
    if (eigcal_model_init(&m, eigcal_projection_from_name(argv[2]), 150.0, 640.0, 400.0,
                          atof(argv[3])) != EIGCAL_OK) return 3;
    if (atof(argv[4]) != 0.0) {
        eigcal_model_set_degree(&m, 1);
        m.a[0] = atof(argv[4]);
    }
    tol = atof(argv[5]);
    if (eigcal_view_bounds_init(&b, &m, 1280, 800, 0.0) != EIGCAL_OK) return 4;
    f = fopen(argv[1], "rb");
    if (!f) return 5;
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    rewind(f);
    pack = malloc((size_t)size);
    if (!pack || fread(pack, 1, (size_t)size, f) != (size_t)size) return 6;
    fclose(f);
    if (eigcal_remap_pack_view(pack, (size_t)size, 0, &t, &v, NULL, NULL) != EIGCAL_OK) return 7;
    for (y = 0; y < t.height; y++)
        for (x = 0; x < t.width; x++) {
            double ex, ey, sx, sy, d;
            if (eigcal_remap_lookup(&t, x, y, &sx, &sy, &valid) != EIGCAL_OK) return 8;
            if (!valid) continue;
            if (eigcal_view_source(&m, &v, &b, x, y, &ex, &ey) != EIGCAL_OK) continue;
            d = hypot(sx - ex, sy - ey);
            if (d > mx) mx = d;
            if (d > tol) over++;
            n++;
        }
    printf("max %.4f px over %ld valid px, %ld over %g px\n", mx, n, over, tol);
    free(pack);
    if (n < atol(argv[6])) return 9;
    return over > 0 ? 10 : 0;
}
EOF
$CC $CFLAGS -o "$T/oracle" "$T/oracle.c" "$BUILD/lib/libeigcal.a" -lm || fail "oracle does not build"

# 1. cylindrical 260 degrees near the lens limit: every mesh format masked to 0.25 px
for f in mesh mesh-cubic ti-ldc dw100; do
    "$BIN/eigcal-lut" "$T/eq.json" --projection cylindrical --fov 260 --size 640x400 \
        --format "$f" --binary -o "$T/cyl_$f.bin" > "$T/cyl_$f.txt"
    before=$(sed -n 's/.*exact model: max \([0-9.e+]*\) px.*/\1/p' "$T/cyl_$f.txt")
    masked=$(sed -n 's/.*px, \([0-9]*\) of them masked.*/\1/p' "$T/cyl_$f.txt")
    awk -v b="$before" 'BEGIN { exit !(b > 50) }' || fail "$f: expected a large error before masking, got $before"
    [ "$masked" -gt 0 ] || fail "$f: nothing masked"
    "$T/oracle" "$T/cyl_$f.bin" equidistant 260 -0.02 0.25 100000 > "$T/or.txt" \
        || { cat "$T/or.txt"; fail "$f: a valid pixel is off by more than 0.25 px ($?)"; }
    echo "cylindrical 260 $f: before $before px, masked $masked; after: $(cat "$T/or.txt")"
    # the pack record carries the check: tolerance (f64 at 232) and the masked count (u32 at 240)
    rec=40
    [ "$(od -An -tu4 -j$((rec + 240)) -N4 "$T/cyl_$f.bin" | tr -d ' ')" = "$masked" ] \
        || fail "$f: pack does not record the masked count"
    [ "$(od -An -tfD -j$((rec + 232)) -N8 "$T/cyl_$f.bin" | tr -d ' ')" = "0.25" ] \
        || fail "$f: pack does not record the tolerance"
done
# a tighter tolerance masks more and still holds
"$BIN/eigcal-lut" "$T/eq.json" --projection cylindrical --fov 260 --size 640x400 \
    --format mesh --max-error 0.05 --binary -o "$T/cyl_tight.bin" > /dev/null
"$T/oracle" "$T/cyl_tight.bin" equidistant 260 -0.02 0.05 10000 > "$T/or.txt" \
    || fail "--max-error 0.05 not met"

# 2. DW100 at yaw -60: its clamped vertices are masked; the mesh needs no masking
"$BIN/eigcal-lut" "$T/st.json" --fov 100 --yaw -60 --format dw100 --binary -o "$T/dw.bin" \
    > "$T/dw.txt"
grep -q "of them masked" "$T/dw.txt" || fail "dw100: no check printed"
masked=$(sed -n 's/.*px, \([0-9]*\) of them masked.*/\1/p' "$T/dw.txt")
[ "$masked" -gt 0 ] || fail "dw100: the clamped edge was not masked"
"$T/oracle" "$T/dw.bin" stereographic 300 0 0.25 800000 > "$T/or.txt" \
    || { cat "$T/or.txt"; fail "dw100: a valid pixel is off by more than 0.25 px"; }
echo "dw100 yaw -60: masked $masked; after: $(cat "$T/or.txt")"
"$BIN/eigcal-lut" "$T/st.json" --fov 100 --yaw -60 --format mesh --binary -o "$T/me.bin" \
    > "$T/me.txt"
grep -q " 0 of them masked" "$T/me.txt" || fail "mesh on the dw100 view was masked"

# 3. --mask none cannot mark them: refused, no file; multi-view all or nothing
expect 1 "$BIN/eigcal-lut" "$T/st.json" --fov 100 --yaw -60 --format dw100 --mask none \
    -o "$T/none.h"
grep -q "eigcal-lut: error: view rotated: [0-9]* valid px of the dw100 table are more than --max-error 0.25 px" "$T/err" \
    || fail "--mask none: wrong message: $(cat "$T/err")"
[ ! -e "$T/none.h" ] || fail "--mask none left a file"
"$BIN/eigcal-lut" "$T/st.json" --fov 100 --view front --format dw100 --mask none \
    -o "$T/front.h" > /dev/null || fail "front alone should pass with --mask none"
expect 1 "$BIN/eigcal-lut" "$T/st.json" --fov 100 --view front,left --format dw100 \
    --mask none -o "$T/two.h"
grep -q "view left" "$T/err" || fail "the failing view is not named"
[ ! -e "$T/two.h" ] || fail "a failed second view left a file"

# 4. device limits
expect 1 "$BIN/eigcal-lut" "$T/st.json" --format dw100 --size 100x75 -o "$T/d.h"
grep -q "DW100 takes output images of 176x144 to 4096x3072 px; this one is 100x75" "$T/err" \
    || fail "dw100 size: $(cat "$T/err")"
expect 1 "$BIN/eigcal-lut" "$T/st.json" --format dw100 --size 1284x800 -o "$T/d.h"
grep -q "steps of 8" "$T/err" || fail "dw100 step: $(cat "$T/err")"
expect 1 "$BIN/eigcal-lut" "$T/st.json" --format ti-ldc --size 16384x64 -o "$T/d.h"
grep -q "at most 16383 px" "$T/err" || fail "ti-ldc size: $(cat "$T/err")"
[ ! -e "$T/d.h" ] || fail "a refused device size left a file"

# 5. memory budget before any allocation (under a 2 GB address-space limit the old code
#    failed on allocation instead, with another message)
# (AddressSanitizer reserves terabytes of shadow address space at start, which ulimit -v
# forbids: under make sanitize this one case runs without the limit, where the budget check
# must refuse the size before anything is allocated just the same.)
if nm "$BIN/eigcal-lut" 2>/dev/null | grep -q __asan_init; then
    expect 1 "$BIN/eigcal-lut" "$T/st.json" --size 32767x32767 --format float -o "$T/big.h"
else
    expect 1 sh -c "ulimit -v 2000000; exec \"$BIN/eigcal-lut\" \"$T/st.json\" --size 32767x32767 --format float -o \"$T/big.h\""
fi
grep -q "more than the memory budget of 536870912 bytes (--max-bytes)" "$T/err" \
    || fail "budget: $(cat "$T/err")"
[ ! -e "$T/big.h" ] || fail "budget refusal left a file"
expect 1 "$BIN/eigcal-lut" "$T/st.json" --view front,left --max-bytes 100K -o "$T/big.h"
grep -q "2 mesh tables of 1280x800" "$T/err" || fail "budget of views: $(cat "$T/err")"
expect 2 "$BIN/eigcal-lut" "$T/st.json" --max-bytes 12Q -o "$T/big.h"
expect 2 "$BIN/eigcal-lut" "$T/st.json" --max-error -1 -o "$T/big.h"

# 6. absurd models
sed 's/"u0":640/"u0":1e300/' "$T/st.json" > "$T/u0.json"
expect 1 "$BIN/eigcal-lut" "$T/u0.json" -o "$T/u.h"
grep -q "u0 = 1e+300 px is outside \[-1280, 2560\]" "$T/err" || fail "u0: $(cat "$T/err")"
sed 's/"f":300/"f":1e300/' "$T/st.json" > "$T/f.json"
expect 1 "$BIN/eigcal-lut" "$T/f.json" -o "$T/u.h"
grep -q "f = 1e+300 px is outside (0, 128000\]" "$T/err" || fail "f: $(cat "$T/err")"
[ ! -e "$T/u.h" ] || fail "an absurd model left a file"

# 7. TI LDC header: aligned tables (three compiler modes), zero padding
"$BIN/eigcal-lut" "$T/st.json" --format ti-ldc --mesh-log2 3 --size 200x120 --name t \
    -o "$T/ti.h" > /dev/null
cat > "$T/ti.c" <<EOF
#include <stdint.h>
#include <stdio.h>
static const char before_it = 1; /* something small ahead of the tables */
#include "$T/ti.h"
int main(void)
{
    const struct eigcal_lut_desc *d = t_views[0];
    size_t per_row = d->stride / 2u, k;
    if ((uintptr_t)t_front_map % 16u != 0 || (uintptr_t)t_front_mask % 16u != 0) return 1;
    if ((uintptr_t)d->map % 16u != 0) return 2;
    if (d->stride % 16u != 0 || d->stride <= (uint32_t)d->cols * 4u) return 3;
    for (k = 0; k < sizeof t_front_map / 2u; k++)
        if (k % per_row >= (size_t)d->cols * 2u && t_front_map[k] != 0) return 4;
    printf("aligned %d\n", before_it);
    return 0;
}
EOF
for mode in "-std=c99" "-std=c11 -DEIGCAL_LUT_NO_ATTRIBUTE" "-std=c99 -DEIGCAL_LUT_NO_ATTRIBUTE"; do
    # shellcheck disable=SC2086
    $CC $CFLAGS $mode -o "$T/ti" "$T/ti.c" || fail "ti-ldc header does not compile ($mode)"
    "$T/ti" > /dev/null || fail "ti-ldc table not aligned or padding not zero ($mode: $?)"
done
grep -q "EIGCAL_LUT_ALIGN16 __attribute__((aligned(16)))" "$T/ti.h" || fail "no alignment attribute"
grep -q "_Alignas(16)" "$T/ti.h" || fail "no C11 fallback"

# 8. a calibration path with "*/" and a newline: the header compiles, no absolute path
mkdir "$T/we*"
nl='
'
evil="$T/we*/cal${nl}ib.json"
cp "$T/st.json" "$evil"
"$BIN/eigcal-lut" "$evil" --size 200x120 --name e -o "$T/evil.h" > /dev/null
printf '#include "%s"\nint main(void) { return e_NVIEWS == 1 ? 0 : 1; }\n' "$T/evil.h" > "$T/evil.c"
$CC $CFLAGS -o "$T/evil" "$T/evil.c" || fail "a path with */ breaks the header"
"$T/evil" || fail "evil header run"
! grep -q "$T" "$T/evil.h" || fail "the header holds an absolute path"
grep -q "calibration: cal_ib.json" "$T/evil.h" || fail "no sanitised base name"
grep -q "command: eigcal-lut cal_ib.json" "$T/evil.h" || fail "no sanitised command"

# 9. eigcal-rectify: all or nothing, budget
cat > "$T/mkpng.c" <<'EOF'
#include "host/io/png_io.h"
int main(int argc, char **argv)
{
    struct eigcal_img8 g;
    char err[256];
    int x, y, rc;
    if (argc != 2 || eigcal_img8_alloc(&g, 1280, 800, 1)) return 1;
    for (y = 0; y < 800; y++)
        for (x = 0; x < 1280; x++) g.data[y * g.stride + x] = (unsigned char)(x ^ y);
    rc = eigcal_png_write8(argv[1], &g, err, sizeof err) ? 1 : 0;
    eigcal_img8_free(&g);
    return rc;
}
EOF
$CC $CFLAGS -o "$T/mkpng" "$T/mkpng.c" "$BUILD/lib/libeigcal-io.a" "$BUILD/lib/libeigcal-util.a" \
    "$BUILD/lib/libeigcal.a" -lpng -lm || fail "cannot build the PNG maker"
"$T/mkpng" "$T/in.png"
mkdir "$T/o_left.png"
expect 1 "$BIN/eigcal-rectify" "$T/st.json" "$T/in.png" "$T/o.png" --view front,left --size 64x48
grep -q "o_left.png is a directory" "$T/err" || fail "rectify: $(cat "$T/err")"
[ ! -e "$T/o_front.png" ] || fail "a failed second view left the first file"
[ -z "$(ls "$T" | grep 'o_front\|tmp')" ] || fail "temporary files left: $(ls "$T")"
"$BIN/eigcal-rectify" "$T/st.json" "$T/in.png" "$T/p.png" --view front,left --size 64x48 \
    > /dev/null
[ -f "$T/p_front.png" ] && [ -f "$T/p_left.png" ] || fail "rectify multi-view"
[ -z "$(ls "$T" | grep 'tmp')" ] || fail "temporary files left: $(ls "$T")"
expect 1 "$BIN/eigcal-rectify" "$T/st.json" "$T/in.png" "$T/q.png" --size 32767x32767
grep -q "more than the memory budget" "$T/err" || fail "rectify budget: $(cat "$T/err")"
[ ! -e "$T/q.png" ] || fail "rectify budget left a file"
expect 2 "$BIN/eigcal-rectify" "$T/st.json" "$T/in.png" "$T/q.png" --max-bytes x

echo "lut_refuse: all checks passed"
