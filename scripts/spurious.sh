#!/bin/sh
# Regenerates every number in docs/spurious-solutions.md (paper section 7.4: spurious
# solutions when orthogonality is left out). Deterministic: the default rendered session
# (seed 1) and a 4-position one, their lines extracted once; then eigcal-calibrate for
# K = 0..8 and the constraint sets c, cp, cpo (default cost, and the paper's cost), K = 5 and
# 8 on the 4-position lines, and K = 8 and K = 5 from other starting guesses, all at the
# tool's own f0 (150 for 640x480). Prints the Markdown tables of the document and leaves
# them in WORK/results.md. About 3 minutes on 2 cores.
#
#   make all && scripts/spurious.sh [WORK] [BUILD]     (defaults /tmp/eigcal-spurious, build)
#
# Cross-check only: a copy of the lines with the header changed to "image 960 720" makes
# the tool pick f0 = 0.3125 * 720 = 225 (and --center 319.5,239.5 puts the start back).
# r(theta) does not depend on f0, so its K = 6..8 fits should agree with the f0 = 150 ones.
# (An earlier build needed this copy because its LM could not move a6..a8 at f0 = 150.)
set -eu
WORK=${1:-/tmp/eigcal-spurious}
BUILD=${2:-build}
B=$BUILD/bin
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
B=$WORK/bin
JOBS=$(nproc 2>/dev/null || echo 2)
CENTER=319.5,239.5 # the centre of the 640x480 image, the tool's default starting point
ITER=300           # LM iterations per fit (default 200; raised so slow K = 8 fits can finish)

echo "== rendering the session (default lens, 10 positions, default noise, seed 1)" >&2
"$B/eigcal-synth" --seed 1 -o "$WORK/session" >&2
echo "== extracting the lines once" >&2
"$B/eigcal-extract" "$WORK/session" -o "$WORK/f150.lines" --quiet
sed '2s/^image 640 480$/image 960 720/' "$WORK/f150.lines" >"$WORK/f225.lines"
echo "== rendering and extracting a second session with 4 positions (seed 1)" >&2
"$B/eigcal-synth" --seed 1 --positions 4 -o "$WORK/session4" >&2
"$B/eigcal-extract" "$WORK/session4" -o "$WORK/p4f150.lines" --quiet
if ! sed -n 2p "$WORK/f225.lines" | grep -qx 'image 960 720'; then
    echo "spurious.sh: error: the lines file does not start with 'image 640 480'" >&2
    exit 1
fi

# One line per fit: NAME LINES ARGS...; run in parallel, each writing runs/NAME.{json,rc,err}.
{
    for c in c cp cpo; do
        for k in 5 8; do
            echo "p4f150_${c}_k$k p4f150 --constraints $c --degree $k"
        done
    done
    for c in c cp cpo; do
        for k in 0 1 2 3 4 5 6 7 8; do
            echo "f150_${c}_k$k f150 --constraints $c --degree $k"
            echo "paper_f150_${c}_k$k f150 --constraints $c --degree $k --paper-j1 --weighting initial"
        done
        for k in 6 7 8; do
            echo "f225_${c}_k$k f225 --constraints $c --degree $k"
        done
        echo "paper_f225_${c}_k8 f225 --constraints $c --degree 8 --paper-j1 --weighting initial"
    done
    for k in 8 5; do
        for c in c cp cpo; do
            p="start_f150_${c}_k$k f150 --constraints $c --degree $k"
            echo "${p%% *}_fov150 ${p#* } --fov-guess 150"
            echo "${p%% *}_fov230 ${p#* } --fov-guess 230"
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
    # the experiment starts from the nominal 190 degrees, as in the paper (no search of f)
    case " $* " in *" --fov-guess "*) ;; *) c="$c --fov-guess 190" ;; esac
    rc=0
    # --allow-degenerate: the drifted c and cp fits this experiment shows are refused by
    # default (issue 9); here they are written, marked "degenerate", so they can be tabulated.
    "$B/eigcal-calibrate" "$WORK/$lines.lines" -o "$WORK/runs/$name.json" \
        --max-iter "$ITER" --allow-degenerate $c "$@" 2>"$WORK/runs/$name.err" || rc=$?
    echo "$rc" >"$WORK/runs/$name.rc"
' <"$WORK/runs.txt"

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
for title, prefix in (('default cost', 'f150'),
                      ('the paper\'s cost (--paper-j1 --weighting initial)', 'paper_f150')):
    for c in ('c', 'cp', 'cpo'):
        print('### f0 = 150, %s, %s\n' % (names[c], title))
        print(HEAD)
        for k in range(9):
            print(line(str(k), '%s_%s_k%d' % (prefix, c, k)))
        print()

print('### Cross-check: the same lines at f0 = 225 (header "image 960 720")\n')
print(HEAD.replace('| K |', '| cost, set, K |', 1))
for c in ('c', 'cp', 'cpo'):
    for k in (6, 7, 8):
        print(line('default, %s, %d' % (c, k), 'f225_%s_k%d' % (c, k)))
for c in ('c', 'cp', 'cpo'):
    print(line('paper, %s, 8' % c, 'paper_f225_%s_k8' % c))
print()

print('### Highest coefficient a_K of the K = 6..8 fits (f0 = 225 values rescaled to f0 = 150)\n')
print('| cost, set, K | a_K at f0 = 150 | a_K from f0 = 225 |\n|:--|--:|--:|')
for pre, lab in (('', 'default'), ('paper_', 'paper')):
    for c in ('c', 'cp', 'cpo'):
        for k in ((6, 7, 8) if pre == '' else (8,)):
            d150, d225 = load('%sf150_%s_k%d' % (pre, c, k))[0], load('%sf225_%s_k%d' % (pre, c, k))[0]
            a150 = '%.4g' % d150['model']['a'][-1] if d150 else 'failed'
            a225 = '%.4g' % (d225['model']['a'][-1] * (150.0 / 225.0) ** (2 * k)) if d225 else 'failed'
            print('| %s, %s, %d | %s | %s |' % (lab, c, k, a150, a225))
print()

print('### Kappa spread (max - min of the ratio over r = 20..400 px) at K = 8, f0 = 150\n')
print('| set | kappa | spread |\n|:--|--:|--:|')
for pre in ('', 'paper_'):
    for c in ('c', 'cp', 'cpo'):
        r, err = row('%sf150_%s_k8' % (pre, c))
        lab = c + (' (paper cost)' if pre else '')
        print('| %s | %.4f | %.4f |' % (lab, r['kappa'], r['spread']) if r else '| %s | %s | |' % (lab, err))
print()

print('### Costs at K = 8, f0 = 150: the spurious fits against the cpo fit\n')
g = {c: load('f150_%s_k8' % c)[0] for c in ('c', 'cp', 'cpo')}
if all(g.values()):
    g1 = g['cpo']['fit']['gamma'][0]
    print('gamma1* = %.6g (the cpo fit\'s sigma^2 estimate, px^2), used for every row.\n' % g1)
    print('| fit | f | J1 (px^2) | J2 | J3 | J1/gamma1* | J1/gamma1* + J2 |\n|:--|--:|--:|--:|--:|--:|--:|')
    for c in ('c', 'cp', 'cpo'):
        cc = g[c]['fit']['cost']
        print('| %s | %.2f | %.4f | %.2f | %.2f | %.1f | %.1f |' % (c, g[c]['model']['f'], cc['J1'], cc['J2'], cc['J3'],
              cc['J1'] / g1, cc['J1'] / g1 + cc['J2']))
    print()

print('### Fits that failed or did not stop as "converged": the last LM iteration\n')
print('| fit | exit | stop | last progress line of eigcal-calibrate |\n|:--|--:|:--|:--|')
for rcf in sorted(os.listdir(os.path.join(work, 'runs'))):
    if not rcf.endswith('.rc'):
        continue
    name = rcf[:-3]
    rc = int(open(os.path.join(work, 'runs', rcf)).read())
    d = load(name)[0]
    stop = d['fit']['stop'] if d else '-'
    if rc != 0 or stop != 'converged':
        prog = [l.strip() for l in open(os.path.join(work, 'runs', name + '.err')) if l.startswith('  K=')]
        print('| %s | %d | %s | `%s` |' % (name, rc, stop, prog[-1] if prog else ''))
print()

print('### 4 positions instead of 10 (second session)\n')
print(HEAD.replace('| K |', '| f0, set, K |', 1))
for v in ('p4f150',):
    for c in ('c', 'cp', 'cpo'):
        for k in (5, 8):
            print(line('%s, %s, %d' % (v[2:].replace('f', ''), c, k), '%s_%s_k%d' % (v, c, k)))
print()

starts = [('fov 190, centre (319.5, 239.5) (default)', None), ('fov 150', 'fov150'), ('fov 230', 'fov230'),
          ('centre (339.5, 239.5)', 'cxp20'), ('centre (319.5, 219.5)', 'cym20'), ('centre (339.5, 259.5)', 'cpp20'),
          ('centre (299.5, 219.5)', 'cmm20')]
for v, k in (('f150', 8), ('f150', 5)):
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
