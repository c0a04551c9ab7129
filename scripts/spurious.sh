#!/bin/sh
# Regenerates every number in docs/spurious-solutions.md (paper section 7.4: spurious
# solutions when orthogonality is left out). Deterministic: the default rendered session
# (seed 1) and a 4-position one, their lines extracted once; then eigcal-calibrate for
# K = 0..8 and the constraint sets c, cp, cpo (default cost, and the paper's cost), K = 5 and
# 8 on the 4-position lines, K = 8 and K = 5 from other starting guesses, and a small probe
# of the LM's normal matrix linked against the core library. Prints the Markdown tables of
# the document and leaves them in WORK/results.md. 3 to 4 minutes on 2 cores.
#
#   make all && scripts/spurious.sh [WORK] [BUILD]     (defaults /tmp/eigcal-spurious, build)
#
# Two variants of the same lines file are fitted:
#   f0=150  the lines as extracted (image 640 480): the tool picks f0 = 0.3125 * 480 = 150;
#   f0=225  the same points with the header changed to "image 960 720", which only changes
#           the conditioning scale f0 (0.3125 * 720 = 225) and the default centre, which
#           --center 319.5,239.5 puts back. r(theta) does not depend on f0; the change is a
#           workaround for the LM being unable to move a6..a8 at f0 = 150 (see the document).
set -eu
WORK=${1:-/tmp/eigcal-spurious}
BUILD=${2:-build}
B=$BUILD/bin
ROOT=$(cd "$(dirname "$0")/.." && pwd)
for t in eigcal-synth eigcal-extract eigcal-calibrate; do
    if [ ! -x "$B/$t" ]; then
        echo "spurious.sh: error: $B/$t is missing; run 'make all' first" >&2
        exit 2
    fi
done
rm -rf "$WORK"
mkdir -p "$WORK/runs" "$WORK/bin"
# Private copies: a rebuild of build/bin during the run must not change (or break) the tools.
for t in eigcal-synth eigcal-extract eigcal-calibrate; do cp "$B/$t" "$WORK/bin/$t"; done
cp "$BUILD/lib/libeigcal.a" "$BUILD/lib/libeigcal-host.a" "$WORK/bin/"
B=$WORK/bin
JOBS=$(nproc 2>/dev/null || echo 2)
CENTER=319.5,239.5 # the centre of the 640x480 image, the tool's default starting point
ITER=300           # LM iterations per fit (default 200; the K = 8 fits at f0 = 225 need more)

echo "== rendering the session (default lens, 10 positions, default noise, seed 1)" >&2
"$B/eigcal-synth" --seed 1 -o "$WORK/session" >&2
echo "== extracting the lines once" >&2
"$B/eigcal-extract" "$WORK/session" -o "$WORK/f150.lines" --quiet
sed '2s/^image 640 480$/image 960 720/' "$WORK/f150.lines" >"$WORK/f225.lines"
echo "== rendering and extracting a second session with 4 positions (seed 1)" >&2
"$B/eigcal-synth" --seed 1 --positions 4 -o "$WORK/session4" >&2
"$B/eigcal-extract" "$WORK/session4" -o "$WORK/p4f150.lines" --quiet
sed '2s/^image 640 480$/image 960 720/' "$WORK/p4f150.lines" >"$WORK/p4f225.lines"
if ! sed -n 2p "$WORK/f225.lines" | grep -qx 'image 960 720'; then
    echo "spurious.sh: error: the lines file does not start with 'image 640 480'" >&2
    exit 1
fi

# One line per fit: NAME LINES ARGS...; run in parallel, each writing runs/NAME.{json,rc,err}.
{
    for v in p4f150 p4f225; do
        for c in c cp cpo; do
            for k in 5 8; do
                echo "${v}_${c}_k$k $v --constraints $c --degree $k"
            done
        done
    done
    for v in f150 f225; do
        for c in c cp cpo; do
            for k in 0 1 2 3 4 5 6 7 8; do
                echo "${v}_${c}_k$k $v --constraints $c --degree $k"
            done
        done
    done
    for c in c cp cpo; do
        for k in 0 1 2 3 4 5 6 7 8; do
            echo "paper_f225_${c}_k$k f225 --constraints $c --degree $k --paper-j1 --weighting initial"
        done
    done
    for vk in f225:8 f150:5; do
        v=${vk%:*} k=${vk#*:}
        for c in c cp cpo; do
            p="start_${v}_${c}_k$k $v --constraints $c --degree $k"
            echo "${p%% *}_fov150 ${p#* } --fov 150"
            echo "${p%% *}_fov230 ${p#* } --fov 230"
            echo "${p%% *}_cxp20 ${p#* } --center 339.5,239.5"
            echo "${p%% *}_cym20 ${p#* } --center 319.5,219.5"
            echo "${p%% *}_cpp20 ${p#* } --center 339.5,259.5"
            echo "${p%% *}_cmm20 ${p#* } --center 299.5,219.5"
        done
    done
} >"$WORK/runs.txt"

echo "== $(wc -l <"$WORK/runs.txt") calibrations on $JOBS cores" >&2
export B WORK CENTER ITER
# shellcheck disable=SC2016
xargs -P "$JOBS" -L 1 sh -c '
    name=$0 lines=$1; shift
    case " $* " in *" --center "*) c="" ;; *) c="--center $CENTER" ;; esac
    rc=0
    "$B/eigcal-calibrate" "$WORK/$lines.lines" -o "$WORK/runs/$name.json" \
        --max-iter "$ITER" $c "$@" 2>"$WORK/runs/$name.err" || rc=$?
    echo "$rc" >"$WORK/runs/$name.rc"
' <"$WORK/runs.txt"

# The LM's normal matrix at the K = 5 collinearity solution with a6 = 0 added (K = 6), at
# f0 = 150 and 225: its diagonal and whether the damped system factors (section "Problems").
cat >"$WORK/hdiag.c" <<'CEOF'
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "eigcal/cost.h"
#include "eigcal/linalg.h"
#include "eigcal/model.h"
#include "host/lines_io.h"
/* hdiag LINES K F0_OF_A F0 U0 V0 F A1 ... : diagonal of the collinearity Hessian and the
 * Cholesky status of H with its diagonal scaled by 1 + lambda, lambda = 1e-4 .. 1e16. */
int main(int argc, char **argv)
{
    struct eigcal_lineset ls;
    struct eigcal_lines L;
    struct eigcal_model m;
    char err[512];
    int i, k, K, P, refused = 0, tried = 0;
    double f0a, f0, g[EIGCAL_MAX_PARAMS], H[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS];
    double Hd[EIGCAL_MAX_PARAMS * EIGCAL_MAX_PARAMS], gam[3] = {1, 0, 0}, j[3], J, lam, *w;
    double dmax = 0.0, dmin = 1e300;
    size_t n;
    if (argc < 8) return 2;
    K = atoi(argv[2]);
    f0a = atof(argv[3]);
    f0 = atof(argv[4]);
    if (eigcal_lineset_read(argv[1], &ls, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 1; }
    L = eigcal_lineset_view(&ls);
    eigcal_model_init(&m, EIGCAL_PROJ_STEREOGRAPHIC, f0, atof(argv[5]), atof(argv[6]), atof(argv[7]));
    eigcal_model_set_degree(&m, K);
    for (k = 0; k < K && 8 + k < argc; k++) {
        double sc = 1.0;
        for (i = 0; i <= k; i++) sc *= (f0 / f0a) * (f0 / f0a);
        m.a[k] = atof(argv[8 + k]) * sc;
    }
    P = K + 3;
    n = eigcal_cost_work_doubles(P, L.nlines);
    w = malloc(n * sizeof *w);
    if (!w || eigcal_cost_eval(&m, &L, EIGCAL_USE_COLLINEAR | EIGCAL_USE_PIXEL_WEIGHTS, gam, j, &J, g, H, w, n))
        return 1;
    printf("diag");
    for (i = 0; i < P; i++) {
        double d = H[i * P + i];
        if (d > dmax) dmax = d;
        if (d < dmin) dmin = d;
        printf(" %.3e", d);
    }
    for (lam = 1e-4; lam < 1e17; lam *= 100.0) {
        memcpy(Hd, H, sizeof(double) * (size_t)(P * P));
        for (i = 0; i < P; i++) Hd[i * P + i] *= 1.0 + lam;
        tried++;
        refused += eigcal_chol_factor(P, Hd) != EIGCAL_OK;
    }
    printf("\nratio %.3e\nrefused %d of %d\n", dmax / dmin, refused, tried);
    free(w);
    return 0;
}
CEOF
HDIAG=ok
"${CC:-cc}" -std=c99 -O1 -D_POSIX_C_SOURCE=200809L -I"$ROOT/include" -I"$ROOT/src" "$WORK/hdiag.c" \
    "$WORK/bin/libeigcal-host.a" "$WORK/bin/libeigcal.a" -lpng -ljansson -lcairo -ljpeg -lm \
    -o "$WORK/hdiag" 2>"$WORK/hdiag.err" || HDIAG=failed
if [ "$HDIAG" = ok ]; then
    args=$(python3 -c 'import json,sys; m=json.load(open(sys.argv[1]))["model"]; print(m["f0"], m["u0"], m["v0"], m["f"], *m["a"])' \
        "$WORK/runs/f150_c_k5.json")
    # shellcheck disable=SC2086 # word splitting into the model's numbers is intended
    set -- $args
    f0a=$1
    shift
    for f0 in 150 225; do
        if "$WORK/hdiag" "$WORK/f150.lines" 6 "$f0a" "$f0" "$@" >"$WORK/hdiag.tmp"; then
            mv "$WORK/hdiag.tmp" "$WORK/hdiag$f0.txt"
        fi
    done
fi

{
echo "Tools: $(cd "$WORK/bin" && sha256sum eigcal-calibrate eigcal-extract eigcal-synth | cut -c1-12 | tr '\n' ' ')(first 12 hex digits of sha256: calibrate, extract, synth)."
echo
python3 - "$WORK" <<'EOF'

import json, math, os, sys

work = sys.argv[1]

def h(proj, t):
    return {'stereographic': 2 * math.tan(t / 2), 'equidistant': t,
            'equisolid': 2 * math.sin(t / 2), 'orthographic': math.sin(t),
            'perspective': math.tan(t)}[proj]

def poly(m, rho):
    return rho + sum(ak * rho ** (2 * k + 3) for k, ak in enumerate(m['a']))

def dpoly(m, rho):
    return 1 + sum((2 * k + 3) * ak * rho ** (2 * k + 2) for k, ak in enumerate(m['a']))

def radius(m, t):
    """r(theta): rho + sum a_k rho^(2k+1) = f h(theta) / f0 on the increasing branch,
    by bisection (None past the end of the branch)."""
    s = m['f'] * h(m['projection'], t) / m['f0']
    hi, step = 0.0, 0.01
    while hi < 50 and poly(m, hi) < s and dpoly(m, hi + step) > 0:
        hi += step
    if poly(m, hi) < s:
        return None
    lo = max(0.0, hi - step)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if poly(m, mid) < s else (lo, mid)
    return 0.5 * (lo + hi) * m['f0']

def theta(m, r):
    """theta(r), stereographic closed form (eq. 3)."""
    return 2 * math.atan(m['f0'] * poly(m, r / m['f0']) / (2 * m['f']))

truth = json.load(open(os.path.join(work, 'session', 'true_lens.json')))['model']
assert truth['projection'] == 'stereographic'
rtrue = [radius(truth, math.radians(t)) for t in range(91)]

def load(name):
    rc = int(open(os.path.join(work, 'runs', name + '.rc')).read())
    if rc != 0:
        err = [l for l in open(os.path.join(work, 'runs', name + '.err')) if 'error' in l]
        return None, rc, (err[-1].split('error: ', 1)[-1].strip() if err else '')
    return json.load(open(os.path.join(work, 'runs', name + '.json'))), rc, ''

def row(name):
    d, rc, err = load(name)
    if d is None:
        return None, 'exit %d: %s' % (rc, err)
    m, fit = d['model'], d['fit']
    tab = {int(r[0]): r[1] for r in d['r_theta']}
    e = []
    for t in range(91):
        r = tab.get(t)
        if r is None:
            r = radius(m, math.radians(t))
        e.append(None if r is None else r - rtrue[t])
    emax = max(abs(x) for x in e if x is not None)
    # kappa: tan(theta_fit(r)) / tan(theta_true(r)) over r = 20..400 px, away from 90 deg.
    ks = []
    for r in range(20, 401, 20):
        tt = theta(truth, r)
        if abs(tt - math.pi / 2) > math.radians(5):
            ks.append(math.tan(theta(m, r)) / math.tan(tt))
    ks.sort()
    kappa, spread = ks[len(ks) // 2], ks[-1] - ks[0]
    c = fit['cost']
    return dict(u0=m['u0'], v0=m['v0'], f=m['f'], J1=c['J1'], J2=c['J2'], J3=c['J3'],
                it=fit['iterations'], stop=fit['stop'], e=e, emax=emax, kappa=kappa,
                spread=spread, a=m['a'], rej=fit['rejected_lines']), ''

def fmt_e(x):
    return 'n/a' if x is None else '%+.2f' % x

HEAD = ('| K | u0 | v0 | f | J1 | J2 | J3 | iter | stop | rej | e(30) | e(60) | e(90) | max e 0-90 | kappa |\n'
        '|--:|--:|--:|--:|--:|--:|--:|--:|:--|--:|--:|--:|--:|--:|--:|')

def line(label, name):
    r, err = row(name)
    if r is None:
        return '| %s | %s |' % (label, err) + ' |' * 13
    return ('| %s | %.2f | %.2f | %.2f | %.6g | %.6g | %.6g | %d | %s | %d | %s | %s | %s | %.2f | %.3f |'
            % (label, r['u0'], r['v0'], r['f'], r['J1'], r['J2'], r['J3'], r['it'], r['stop'], r['rej'],
               fmt_e(r['e'][30]), fmt_e(r['e'][60]), fmt_e(r['e'][90]), r['emax'], r['kappa']))

print('True lens: u0 = %.2f, v0 = %.2f, f = %.2f, f0 = %.0f, a = %s; true r(30, 60, 90 deg) = %.2f, %.2f, %.2f px.\n'
      % (truth['u0'], truth['v0'], truth['f'], truth['f0'], truth['a'], rtrue[30], rtrue[60], rtrue[90]))
for name, what in (('f150_cpo_k2', 'default session (10 positions)'), ('p4f150_cpo_k5', '4-position session')):
    d = load(name)[0]
    if d:
        fi = d['fit']
        print('Lines of the %s: %d lines, %d points, %d groups, %d orthogonal pairs, reaching %.1f degrees (%s).\n'
              % (what, fi['lines'] + fi['rejected_lines'], fi['points'], fi['groups'], fi['ortho_pairs'],
                 d['coverage']['theta_max_deg'], name))
print('e(t) = r_fit(t) - r_true(t) in px; kappa = tan(theta_fit(r)) / tan(theta_true(r)) (median over r = 20..400 px; 1 = the true lens).\n')
names = {'c': 'collinearity only (c)', 'cp': 'collinearity + parallelism (cp)',
         'cpo': 'collinearity + parallelism + orthogonality (cpo)'}
for v in ('f150', 'f225'):
    for c in ('c', 'cp', 'cpo'):
        print('### %s, %s\n' % (v.replace('f', 'f0 = '), names[c]))
        print(HEAD)
        for k in range(9):
            print(line(str(k), '%s_%s_k%d' % (v, c, k)))
        print()

for c in ('c', 'cp', 'cpo'):
    print('### f0 = 225, %s, the paper\'s cost (--paper-j1 --weighting initial)\n' % names[c])
    print(HEAD)
    for k in range(9):
        print(line(str(k), 'paper_f225_%s_k%d' % (c, k)))
    print()

print('### Kappa spread (max - min of the ratio over r = 20..400 px) at K = 8, f0 = 225\n')
print('| set | kappa | spread |\n|:--|--:|--:|')
for c in ('c', 'cp', 'cpo'):
    r, err = row('f225_%s_k8' % c)
    print('| %s | %.4f | %.4f |' % (c, r['kappa'], r['spread']) if r else '| %s | %s | |' % (c, err))
print()

print('### Costs at K = 8, f0 = 225: the spurious fits against the cpo fit\n')
g = {c: load('f225_%s_k8' % c)[0] for c in ('c', 'cp', 'cpo')}
if all(g.values()):
    g1 = g['cpo']['fit']['gamma'][0]
    print('gamma1* = %.6g (the cpo fit\'s sigma^2 estimate, px^2), used for every row.\n' % g1)
    print('| fit | f | J1 (px^2) | J2 | J3 | J1/gamma1* | J1/gamma1* + J2 |\n|:--|--:|--:|--:|--:|--:|--:|')
    for c in ('c', 'cp', 'cpo'):
        cc = g[c]['fit']['cost']
        print('| %s | %.2f | %.4f | %.2f | %.2f | %.1f | %.1f |' % (c, g[c]['model']['f'], cc['J1'], cc['J2'], cc['J3'],
              cc['J1'] / g1, cc['J1'] / g1 + cc['J2']))
    print()

print('### The last LM iteration of the fits that failed\n')
print('| fit | last progress line of eigcal-calibrate |\n|:--|:--|')
for rcf in sorted(os.listdir(os.path.join(work, 'runs'))):
    if rcf.endswith('.rc') and int(open(os.path.join(work, 'runs', rcf)).read()) != 0:
        name = rcf[:-3]
        prog = [l.strip() for l in open(os.path.join(work, 'runs', name + '.err')) if l.startswith('  K=')]
        print('| %s | `%s` |' % (name, prog[-1] if prog else ''))
print()

print('### The normal matrix at K = 6 (the K = 5 c solution, f0 = 150 lines, a6 = 0)\n')
if all(os.path.exists(os.path.join(work, 'hdiag%s.txt' % f0)) for f0 in ('150', '225')):
    print('| f0 | diagonal of H (u0, v0, f, a1..a6) | max/min | damped systems refused (lambda = 1e-4..1e16) |\n|--:|:--|--:|--:|')
    for f0 in ('150', '225'):
        t = dict(l.split(' ', 1) for l in open(os.path.join(work, 'hdiag%s.txt' % f0)).read().splitlines())
        print('| %s | %s | %s | %s |' % (f0, t['diag'].replace(' ', ', '), t['ratio'], t['refused']))
    print('\nThe factorisation refuses a pivot below max(diag) x n x DBL_EPSILON; 1/(9 DBL_EPSILON) = %.2e.\n' % (1 / (9 * 2.220446049250313e-16)))
else:
    print('(the Hessian probe did not compile or run: see WORK/hdiag.err)\n')

print('### 4 positions instead of 10 (second session)\n')
print(HEAD.replace('| K |', '| f0, set, K |', 1))
for v in ('p4f150', 'p4f225'):
    for c in ('c', 'cp', 'cpo'):
        for k in (5, 8):
            print(line('%s, %s, %d' % (v[2:].replace('f', ''), c, k), '%s_%s_k%d' % (v, c, k)))
print()

starts = [('fov 190, centre (319.5, 239.5) (default)', None), ('fov 150', 'fov150'), ('fov 230', 'fov230'),
          ('centre (339.5, 239.5)', 'cxp20'), ('centre (319.5, 219.5)', 'cym20'), ('centre (339.5, 259.5)', 'cpp20'),
          ('centre (299.5, 219.5)', 'cmm20')]
for v, k in (('f225', 8), ('f150', 5)):
    print('### K = %d from other starting guesses (f0 = %s)\n' % (k, v[1:]))
    print(HEAD.replace('| K |', '| start |', 1))
    for c in ('c', 'cp', 'cpo'):
        print('| **%s** |' % c + ' |' * 14)
        for label, tag in starts:
            print(line(label, '%s_%s_k%d' % (v, c, k) if tag is None else 'start_%s_%s_k%d_%s' % (v, c, k, tag)))
    print()
EOF
} | tee "$WORK/results.md"
echo "== wrote $WORK/results.md" >&2
