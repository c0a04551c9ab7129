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
echo "install e2e: ok ($out)"
