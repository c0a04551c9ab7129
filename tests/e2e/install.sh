#!/bin/sh
# make install into a DESTDIR, then build and run a program against the installed header,
# static library and eigcal.pc (the plain build only; the sanitizer build is not installed).
set -eu
[ "${EIGCAL_BUILD:-build}" = build ] || { echo "skipped for ${EIGCAL_BUILD}"; exit 0; }
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
make -s install PREFIX=/usr DESTDIR="$T/root" >/dev/null
pc="$T/root/usr/lib/pkgconfig/eigcal.pc"
[ -f "$pc" ] && grep -q '^prefix=/usr$' "$pc" || { echo "FAIL: eigcal.pc"; exit 1; }
[ -x "$T/root/usr/bin/eigcal-calibrate" ] || { echo "FAIL: tools not installed"; exit 1; }
readelf -d "$T/root/usr/lib/libeigcal.so.0" | grep -q 'SONAME.*libeigcal.so.0' || { echo "FAIL: soname"; exit 1; }
cat > "$T/p.c" <<'C'
#include <stdio.h>
#include <eigcal/eigcal.h>
int main(void)
{
    double A[9] = {2, 1, 0, 1, 2, 0, 0, 0, 5}, w[3], V[9];
    struct eigcal_model m;
    double r;
    if (eigcal_eig3_sym(A, w, V) != EIGCAL_OK) return 1;
    if (eigcal_model_init(&m, EIGCAL_PROJ_EQUIDISTANT, 150, 320, 240, 100) != EIGCAL_OK) return 1;
    if (eigcal_model_radius(&m, 1.0, &r) != EIGCAL_OK) return 1;
    printf("%.6f %.6f %.6f %.6f\n", w[0], w[1], w[2], r);
    return 0;
}
C
cflags=$(sed -n 's/^Cflags: //p' "$pc" | sed "s|\${includedir}|$T/root/usr/include|")
cc -std=c99 $cflags "$T/p.c" "$T/root/usr/lib/libeigcal.a" -lm -o "$T/p"
out=$("$T/p")
[ "$out" = "1.000000 3.000000 5.000000 100.000000" ] || { echo "FAIL: got '$out'"; exit 1; }
cc -std=c99 $cflags "$T/p.c" -L"$T/root/usr/lib" -leigcal -lm -o "$T/ps"
[ "$(LD_LIBRARY_PATH=$T/root/usr/lib "$T/ps")" = "$out" ] || { echo "FAIL: shared library"; exit 1; }

# The file library, found only through pkg-config (eigcal-files.pc, which requires eigcal.pc):
# read the example calibration, project a ray 40 degrees off the axis, check the lens equation
# by hand, write the calibration again and read a lines file.
[ -f "$T/root/usr/lib/pkgconfig/eigcal-files.pc" ] || { echo "FAIL: eigcal-files.pc not installed"; exit 1; }
[ -f "$T/root/usr/include/eigcal/files/calib_io.h" ] || { echo "FAIL: file headers not installed"; exit 1; }
cat > "$T/f.c" <<'C'
#include <math.h>
#include <stdio.h>
#include <eigcal/eigcal.h>
#include <eigcal/files/calib_io.h>
#include <eigcal/files/lines_io.h>
static struct eigcal_calib c, back;
int main(int argc, char **argv)
{
    char err[512];
    struct eigcal_lineset ls;
    double th = 40.0 * 3.14159265358979323846 / 180.0, X[3], x, y, rho, lhs, g;
    if (argc != 4) return 2;
    if (eigcal_calib_read(argv[1], &c, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); return 1; }
    X[0] = sin(th); X[1] = 0.0; X[2] = cos(th);
    if (eigcal_model_project(&c.model, X, &x, &y) != EIGCAL_OK) return 1;
    rho = (x - c.model.u0) / c.model.f0;
    lhs = rho;
    for (int k = 0; k < c.model.degree; k++) lhs += c.model.a[k] * pow(rho, 2 * k + 3);
    g = 2.0 * c.model.f * tan(th / 2.0) / c.model.f0; /* stereographic */
    if (fabs(lhs - g) > 1e-9 || fabs(y - c.model.v0) > 1e-9) { fprintf(stderr, "lens equation off\n"); return 1; }
    if (eigcal_calib_write(argv[2], &c, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); return 1; }
    if (eigcal_calib_read(argv[2], &back, err, sizeof err) != 0 || back.model.f != c.model.f) return 1;
    if (eigcal_lineset_read(argv[3], &ls, err, sizeof err) != 0) { fprintf(stderr, "%s\n", err); return 1; }
    printf("%.6f %.6f %d\n", x, y, ls.nlines);
    eigcal_lineset_free(&ls);
    return 0;
}
C
export PKG_CONFIG_PATH="$T/root/usr/lib/pkgconfig" PKG_CONFIG_SYSROOT_DIR="$T/root"
cc -std=c99 -D_POSIX_C_SOURCE=200809L $(pkg-config --cflags eigcal-files) "$T/f.c" -o "$T/f" $(pkg-config --libs eigcal-files) -lm
fout=$(LD_LIBRARY_PATH=$T/root/usr/lib "$T/f" examples/stereo640_true.json "$T/w.json" examples/stereo640_noisy.lines)
cc -std=c99 -D_POSIX_C_SOURCE=200809L -static-libgcc $(pkg-config --cflags eigcal-files) "$T/f.c" -o "$T/fs" \
  -Wl,-Bstatic $(pkg-config --static --libs-only-l eigcal-files | sed 's/-lm//g') -Wl,-Bdynamic \
  $(pkg-config --static --libs-only-L eigcal-files) -lz -lm
[ "$("$T/fs" examples/stereo640_true.json "$T/w2.json" examples/stereo640_noisy.lines)" = "$fout" ] || { echo "FAIL: static file library"; exit 1; }
case "$fout" in *" "*" "[1-9]*) ;; *) echo "FAIL: file library gave '$fout'"; exit 1 ;; esac
# The Python module: installed as PREFIX/share/eigcal/python/eigcal.py, it loads the installed
# libraries (PREFIX/lib) by itself, from any folder, and projects through them.
py="$T/root/usr/share/eigcal/python/eigcal.py"
[ -f "$py" ] || { echo "FAIL: python/eigcal.py not installed"; exit 1; }
cp examples/stereo640_true.json "$T/cal.json"
pyout=$(cd "$T" && env -u EIGCAL_LIB PYTHONDONTWRITEBYTECODE=1 /usr/bin/python3 -c "
import sys; sys.path.insert(0, '$T/root/usr/share/eigcal/python')
import eigcal
core, files = eigcal.library_paths()
assert core.startswith('$T/root/usr/lib/') and files.startswith('$T/root/usr/lib/'), (core, files)
import json
m = json.load(open('cal.json'))['model']
x, y = eigcal.load('cal.json').project([0.0, 0.0, 1.0], as_numpy=False)
assert abs(x - m['u0']) < 1e-9 and abs(y - m['v0']) < 1e-9, (x, y, m)
print('%.3f %.3f' % (x, y))") || { echo "FAIL: the installed python module"; exit 1; }
[ -n "$pyout" ] || { echo "FAIL: no output from the installed python module"; exit 1; }
echo "installed python module: axis at $pyout"
echo "install e2e: ok ($out; file library: $fout)"
