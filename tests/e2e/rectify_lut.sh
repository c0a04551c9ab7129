#!/bin/sh
# End to end: eigcal-lut headers and packs compiled into a small C program that checks the
# descriptors and runs the integer remap; eigcal-rectify on a PNG, compared with that
# runtime remap (within 1 grey level on a smooth image); usage and data errors.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir rl
e2e_cflags

cat > "$T/calib.json" <<'EOF'
{"format":"eigcal-calibration","version":1,"image":{"width":640,"height":480},
 "model":{"projection":"stereographic","f0":150,"u0":320,"v0":240,"f":150,"a":[]}}
EOF

# 1. a mesh header with three views; the figures are printed
"$BIN/eigcal-lut" "$T/calib.json" --view front,left,right --format mesh --mesh-log2 4 \
    --name cam -o "$T/lut_mesh.h" > "$T/lut.out"
cat "$T/lut.out"
grep -q "error vs exact map: max" "$T/lut.out" || fail "no error figures printed"
grep -q "memory: map 10168" "$T/lut.out" || fail "no memory size printed"
hash=$(sed -n 's/.*calibration hash \(0x[0-9a-f]*\).*/\1/p' "$T/lut.out")
[ -n "$hash" ] || fail "no hash printed"
grep -q "interpolation error against the exact map" "$T/lut_mesh.h" || fail "no error comment"

cat > "$T/check_mesh.c" <<EOF
#include <stdio.h>
#include <string.h>
#include "eigcal/remap.h"
#include "$T/lut_mesh.h"
int main(void)
{
    static uint8_t frame[640 * 480], out[640 * 480];
    struct eigcal_image8 src = { 640, 480, 1, 640, frame }, dst = { 640, 480, 1, 640, out };
    int i, nonfill = 0;
    if (cam_NVIEWS != 3) return 1;
    if (strcmp(cam_views[1]->name, "left") != 0) return 2;
    for (i = 0; i < cam_NVIEWS; i++) {
        const struct eigcal_lut_desc *d = cam_views[i];
        if (d->format != 2 || d->width != 640 || d->height != 480) return 3;
        if (d->src_width != 640 || d->src_height != 480 || d->mesh_log2 != 4) return 4;
        if (d->cols != 41 || d->rows != 31 || d->map_bytes != 41u * 31u * 8u) return 5;
        if (d->mask_bytes != 80u * 480u || d->frac != 0 || d->frac_bits != 8) return 6;
        if (d->calib_hash != UINT64_C($hash)) return 7;
        if (!(d->err_max_px < 0.2)) return 8;
    }
    if (sizeof cam_front_map != cam_front.map_bytes) return 9;
    if (sizeof cam_left_mask != cam_left.mask_bytes) return 10;
    for (i = 0; i < 640 * 480; i++) frame[i] = (uint8_t)(1 + i % 200);
    if (eigcal_remap_u8(&cam_front_table, &src, &dst, 0, 0, EIGCAL_PLANE_FULL, 0) != EIGCAL_OK)
        return 11;
    for (i = 0; i < 640 * 480; i++) nonfill += out[i] != 0;
    if (nonfill < 640 * 400) return 12;
    printf("mesh header ok: %d views, %d px remapped\n", cam_NVIEWS, nonfill);
    return 0;
}
EOF
$CC $CFLAGS -o "$T/check_mesh" "$T/check_mesh.c" "$BUILD/lib/libeigcal.a" -lm || fail "mesh header does not compile"
"$T/check_mesh" || fail "mesh descriptor check failed ($?)"

# 1b. the same views with span tables instead of bit masks give the same bytes
"$BIN/eigcal-lut" "$T/calib.json" --view front,left,up --format mesh --mask spans \
    --name sp -o "$T/lut_spans.h" > "$T/spans.out"
grep -q "mask 0 + spans 1920" "$T/spans.out" || fail "spans size not printed"
"$BIN/eigcal-lut" "$T/calib.json" --view front,left,up --format mesh --name bits \
    -o "$T/lut_bits.h" > /dev/null
cat > "$T/check_spans.c" <<EOF
#include <stdio.h>
#include <string.h>
#include "eigcal/remap.h"
#include "$T/lut_spans.h"
#include "$T/lut_bits.h"
int main(void)
{
    static uint8_t frame[640 * 480], a[640 * 480], b[640 * 480];
    struct eigcal_image8 src = { 640, 480, 1, 640, frame };
    struct eigcal_image8 da = { 640, 480, 1, 640, a }, db = { 640, 480, 1, 640, b };
    const struct eigcal_remap_table *ts[3] = { &sp_front_table, &sp_left_table, &sp_up_table };
    const struct eigcal_remap_table *tb[3] = { &bits_front_table, &bits_left_table, &bits_up_table };
    int i;
    for (i = 0; i < 640 * 480; i++) frame[i] = (uint8_t)(1 + (i * 7) % 250);
    if (sp_front.mask != 0 || sp_front.mask_bytes != 0 || sp_front.span_runs != 1) return 1;
    if (sp_front.spans_bytes != 480u * 4u || sizeof sp_front_spans != sp_front.spans_bytes) return 2;
    if (sp_up.span_runs < 1 || bits_front.spans != 0) return 3;
    for (i = 0; i < 3; i++) {
        if (eigcal_remap_u8(ts[i], &src, &da, 0, 0, EIGCAL_PLANE_FULL, 0)) return 4;
        if (eigcal_remap_u8(tb[i], &src, &db, 0, 0, EIGCAL_PLANE_FULL, 0)) return 5;
        if (memcmp(a, b, sizeof a) != 0) return 6;
    }
    printf("spans header ok: same bytes as the bit masks\n");
    return 0;
}
EOF
$CC $CFLAGS -o "$T/check_spans" "$T/check_spans.c" "$BUILD/lib/libeigcal.a" -lm || fail "spans header does not compile"
"$T/check_spans" || fail "spans check failed ($?)"

# 2. every other format compiles and describes itself (a small view keeps them short; the
#    DW100 takes nothing below 176x144)
for f in float opencv ti-ldc dw100 mesh-cubic; do
    W=160; H=120
    [ "$f" = dw100 ] && { W=176; H=144; }
    step=""   # --mesh-log2 is a usage error with the formats of a fixed step
    case $f in ti-ldc|mesh-cubic) step="--mesh-log2 3" ;; esac
    # shellcheck disable=SC2086
    "$BIN/eigcal-lut" "$T/calib.json" --format "$f" $step --size ${W}x$H --fov 100 \
        --name t -o "$T/lut_$f.h" > /dev/null
    cat > "$T/check_$f.c" <<EOF
#include "$T/lut_$f.h"
int main(void)
{
    const struct eigcal_lut_desc *d = t_views[0];
    if (t_NVIEWS != 1 || d->width != $W || d->height != $H) return 1;
    if (sizeof t_front_map != d->map_bytes || sizeof t_front_mask != d->mask_bytes) return 2;
    if (d->format == 1 && d->frac_bytes != 160u * 120u * 2u) return 3;
    if (d->format == 3 && (d->stride % 16u != 0 || d->cols != 21)) return 4;
    if (d->format == 4 && (d->cols != 12 || d->rows != 10)) return 5;
    if (d->format == 5 && (d->cols != 21 || d->rows != 16 || d->mesh_log2 != 3)) return 6;
    return 0;
}
EOF
    $CC $CFLAGS -o "$T/check_$f" "$T/check_$f.c" || fail "$f header does not compile"
    "$T/check_$f" || fail "$f descriptor check failed ($?)"
done

# 3. a binary pack: magic, version, view count
"$BIN/eigcal-lut" "$T/calib.json" --view front,down --format opencv --size 64x48 --binary \
    -o "$T/lut.bin" > /dev/null
[ "$(head -c 8 "$T/lut.bin")" = "EIGCALUT" ] || fail "bad pack magic"
nv=$(od -An -tu4 -j12 -N4 "$T/lut.bin" | tr -d ' ')
[ "$nv" = "2" ] || fail "pack holds $nv views, expected 2"
sz=$(wc -c < "$T/lut.bin")
[ "$sz" -ge $((40 + 2 * 256 + 2 * (64 * 48 * 6 + 384))) ] || fail "pack too small ($sz bytes)"

# 4. errors: usage (2), bad data (1), and no partial output
set +e
"$BIN/eigcal-lut" "$T/calib.json" --format jpeg -o "$T/x.h" 2> "$T/err"; rc=$?
set -e
[ "$rc" = 2 ] || fail "bad --format gave exit $rc, expected 2"
grep -q "eigcal-lut: error:" "$T/err" || fail "no error message"
echo '{"format":"eigcal-calibration"}' > "$T/bad.json"
set +e
"$BIN/eigcal-lut" "$T/bad.json" -o "$T/x.h" 2> "$T/err"; rc=$?
set -e
[ "$rc" = 1 ] || fail "bad calibration gave exit $rc, expected 1"
[ ! -e "$T/x.h" ] || fail "a failed run left $T/x.h"
"$BIN/eigcal-lut" --help | grep -q "Usage" || fail "no --help"
"$BIN/eigcal-rectify" --help | grep -q "out_front.png" || fail "rectify --help"

# 5. eigcal-rectify on a PNG, against the integer runtime on the same view
cat > "$T/mkpng.c" <<'EOF'
#include <math.h>
#include <stdio.h>
#include "host/io/png_io.h"
int main(int argc, char **argv)
{
    struct eigcal_img8 g, c;
    char err[256];
    int x, y;
    if (argc != 3 || eigcal_img8_alloc(&g, 640, 480, 1) || eigcal_img8_alloc(&c, 640, 480, 3))
        return 1;
    for (y = 0; y < 480; y++)
        for (x = 0; x < 640; x++) {
            double v = 128.0 + 100.0 * sin(0.02 * x) * cos(0.025 * y);
            g.data[y * g.stride + x] = (unsigned char)v;
            c.data[y * c.stride + 3 * x] = (unsigned char)v;
            c.data[y * c.stride + 3 * x + 1] = (unsigned char)(x * 255 / 639);
            c.data[y * c.stride + 3 * x + 2] = (unsigned char)(y * 255 / 479);
        }
    if (eigcal_png_write8(argv[1], &g, err, sizeof err) || eigcal_png_write8(argv[2], &c, err, sizeof err)) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    eigcal_img8_free(&g);
    eigcal_img8_free(&c);
    return 0;
}
EOF
$CC $CFLAGS -o "$T/mkpng" "$T/mkpng.c" "$BUILD/lib/libeigcal-io.a" "$BUILD/lib/libeigcal-util.a" "$BUILD/lib/libeigcal.a" -lpng -lm \
    || fail "cannot build the PNG maker"
"$T/mkpng" "$T/in.png" "$T/in_rgb.png"
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in.png" "$T/out.png" --view front,left --fov 100
[ -f "$T/out_front.png" ] && [ -f "$T/out_left.png" ] || fail "no per-view outputs"
# (the view compared with the runtime below: 320x240 keeps the generated headers, compiled
# into the programs below and for the Cortex-M4, a quarter of the 640x480 size)
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in.png" "$T/small.png" --fov 100 --size 320x240
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in_rgb.png" "$T/rot.png" --yaw 30 --pitch 10 --size 320x240
[ -f "$T/rot.png" ] || fail "no rotated output"
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in.png" "$T/pano.png" --projection equirect --fov 200 --size 400x200
[ -f "$T/pano.png" ] || fail "no panorama"
set +e
"$BIN/eigcal-rectify" "$T/calib.json" "$T/in.png" "$T/cov.png" --covered-only 2> "$T/err"; rc=$?
set -e
[ "$rc" = 1 ] || fail "--covered-only without coverage gave $rc, expected 1"
[ ! -e "$T/cov.png" ] || fail "failed rectify left a file"

"$BIN/eigcal-lut" "$T/calib.json" --view front --format opencv --fov 100 --size 320x240 \
    --name ocv -o "$T/lut_ocv.h" > /dev/null
"$BIN/eigcal-lut" "$T/calib.json" --view front --format mesh-cubic --fov 100 --size 320x240 \
    --name cub -o "$T/lut_cub.h" > /dev/null
# The generated tables are compiled once, into tables.o (data only: -O0, no sanitizer), which the
# comparison and the programs of section 6 link: rl_tables[] = the three mesh views, the
# opencv and the mesh-cubic view.
cat > "$T/tables.h" <<EOF
#include "eigcal/remap.h"
extern const struct eigcal_remap_table *const rl_tables[5];
EOF
cat > "$T/tables.c" <<EOF
#include "$T/tables.h"
#include "$T/lut_mesh.h"
#include "$T/lut_ocv.h"
#include "$T/lut_cub.h"
const struct eigcal_remap_table *const rl_tables[5] = {
    &cam_front_table, &cam_left_table, &cam_right_table, &ocv_front_table, &cub_front_table
};
EOF
$CC $BASEFLAGS -O0 -c -o "$T/tables.o" "$T/tables.c" || fail "the generated tables do not compile"
cat > "$T/cmp.c" <<EOF
#include <stdio.h>
#include <stdlib.h>
#include "host/io/png_io.h"
#include "$T/tables.h"
int main(void)
{
    const struct eigcal_remap_table *const *t = rl_tables + 3; /* opencv, mesh-cubic */
    struct eigcal_img8 in, ref;
    static uint8_t out[320 * 240];
    char err[256];
    int i, k, worst_all = 0;
    if (eigcal_png_read8("$T/in.png", 1, &in, err, sizeof err)) return 1;
    if (eigcal_png_read8("$T/small.png", 1, &ref, err, sizeof err)) return 2;
    if (ref.width != 320 || ref.height != 240) return 5;
    for (k = 0; k < 2; k++) {
        struct eigcal_image8 s = { in.width, in.height, 1, (ptrdiff_t)in.stride, in.data };
        struct eigcal_image8 d = { 320, 240, 1, 320, out };
        int worst = 0, diff = 0;
        if (t[k]->width != 320 || t[k]->height != 240) return 6;
        if (eigcal_remap_u8(t[k], &s, &d, 0, 0, EIGCAL_PLANE_FULL, 0)) return 3;
        for (i = 0; i < 320 * 240; i++) {
            int e = abs((int)out[i] - (int)ref.data[(i / 320) * ref.stride + i % 320]);
            if (e > worst) worst = e;
            diff += e != 0;
        }
        printf("runtime (%s table) vs eigcal-rectify: max %d grey levels, %d px differ\n",
               eigcal_remap_format_name(t[k]->format), worst, diff);
        if (worst > worst_all) worst_all = worst;
    }
    eigcal_img8_free(&in);
    eigcal_img8_free(&ref);
    return worst_all <= 1 ? 0 : 4;
}
EOF
$CC $CFLAGS -o "$T/cmp" "$T/cmp.c" "$T/tables.o" "$BUILD/lib/libeigcal-io.a" "$BUILD/lib/libeigcal-util.a" "$BUILD/lib/libeigcal.a" -lpng -lm \
    || fail "cannot build the comparison"
"$T/cmp" || fail "runtime remap differs from eigcal-rectify by more than 1 grey level"
# 6. the integer runtime gives the same bytes whatever the compiler and optimisation: the
#    core compiled into one program per compiler, fed the same generated tables
cat > "$T/det.c" <<EOF
#include <stdio.h>
#include "$T/tables.h"
static uint8_t frame[640 * 480], chroma[320 * 240], out[640 * 480];
static uint64_t fnv(uint64_t h, const uint8_t *p, size_t n)
{
    while (n--) h = (h ^ *p++) * UINT64_C(0x100000001b3);
    return h;
}
int main(void)
{
    const struct eigcal_remap_table *const *t = rl_tables;
    struct eigcal_image8 src = { 640, 480, 1, 640, frame }, csrc = { 320, 240, 1, 320, chroma };
    uint64_t h = UINT64_C(0xcbf29ce484222325);
    int i, y;
    for (i = 0; i < 640 * 480; i++) frame[i] = (uint8_t)((i * 2654435761u) >> 24);
    for (i = 0; i < 320 * 240; i++) chroma[i] = (uint8_t)((i * 40503u) >> 8);
    for (i = 0; i < 5; i++) {
        const int w = t[i]->width, ht = t[i]->height, cw = w / 2, ch = ht / 2;
        struct eigcal_image8 d = { w, ht, 1, w, out };
        if (eigcal_remap_u8(t[i], &src, &d, 0, 0, EIGCAL_PLANE_FULL, 0)) return 1;
        h = fnv(h, out, (size_t)w * (size_t)ht);
        for (y = 0; y < ch; y += 16) {  /* 4:2:0 chroma in 16-row strips */
            struct eigcal_image8 s = { cw, ch - y < 16 ? ch - y : 16, 1, cw, out + y * cw };
            if (eigcal_remap_u8(t[i], &csrc, &s, 0, y, EIGCAL_PLANE_420, 128)) return 2;
        }
        h = fnv(h, out, (size_t)cw * (size_t)ch);
    }
    printf("%016llx\n", (unsigned long long)h);
    return 0;
}
EOF
# The library's own build (libeigcal.a: $CC with the Makefile's REMAP_OPT, -O3) first, then
# the runtime compiled from source by each compiler (det.c calls only eigcal_remap_u8).
# EIGCAL_QUICK: the library and one build from source, still two compilers and two
# optimization levels (the library's $CC -O3 stands for the "$CC -O3" build).
$CC $CFLAGS -o "$T/det" "$T/det.c" "$T/tables.o" "$BUILD/lib/libeigcal.a" -lm || fail "det.c: libeigcal.a"
hashes=$("$T/det") || fail "det run: libeigcal.a"
echo "runtime output hash with libeigcal.a: $hashes"
compilers='"$CC -O0" "$CC -O3" "clang -O2" "clang -O0 -fsanitize=undefined -fno-sanitize-recover=all"'
[ -n "${EIGCAL_QUICK:-}" ] && compilers='"clang -O0 -fsanitize=undefined -fno-sanitize-recover=all"'
eval "set -- $compilers"
for cc_opt in "$@"; do
    set -- $cc_opt
    command -v "$1" > /dev/null 2>&1 || continue
    $cc_opt $CFLAGS -o "$T/det" "$T/det.c" "$T/tables.o" "$ROOT"/src/core/remap_run.c -lm || fail "det.c: $cc_opt"
    hv=$("$T/det") || fail "det run: $cc_opt"
    echo "runtime output hash with $cc_opt: $hv"
    hashes="$hashes $hv"
done
[ "$(echo $hashes | tr ' ' '\n' | sort -u | wc -l)" = 1 ] || fail "runtime bytes differ between compilers"
if command -v arm-none-eabi-gcc > /dev/null 2>&1; then
    for f in det tables; do
        arm-none-eabi-gcc $BASEFLAGS -mthumb -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os \
            -c -o "$T/${f}_m4.o" "$T/$f.c" || fail "$f.c does not build for Cortex-M4"
    done
fi

echo "rectify_lut: all checks passed"
