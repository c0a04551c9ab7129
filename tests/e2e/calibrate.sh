#!/bin/sh
# End-to-end runs of eigcal-calibrate: a known answer from the committed example, and
# malformed lines files that must fail with exit 1, a line number and no output file.
set -u
. "$(dirname "$0")/lib.sh"
e2e_tmpdir calibrate

# 1. The example (stereographic lens with odd terms, 0.3 px noise) against its true lens.
"$BIN/eigcal-calibrate" examples/stereo640_noisy.lines -o "$T/c.json" --degree 3 --quiet || fail "calibrate exited $?"
[ -f "$T/c.json" ] || fail "no calibration file"
python3 - "$T/c.json" examples/stereo640_true.json <<'PY' || fail "calibration off the truth"
import json, math, sys
est, tru = (json.load(open(p)) for p in sys.argv[1:3])
def r_of(m, t):
    # invert eq. (2) for the stereographic base by bisection on the monotone branch
    lo, hi = 0.0, 3.0 * m["f0"]
    q = m["f"] * 2 * math.tan(t / 2) / m["f0"]
    P = lambda rho: rho + sum(a * rho ** (2 * k + 3) for k, a in enumerate(m["a"]))
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if P(mid / m["f0"]) < q else (lo, mid)
    return lo
worst = max(abs(r_of(est["model"], math.radians(d)) - r_of(tru["model"], math.radians(d))) for d in range(0, 91))
pp = math.hypot(est["model"]["u0"] - tru["model"]["u0"], est["model"]["v0"] - tru["model"]["v0"])
print("r(theta) max error 0-90 deg: %.3f px, principal point off by %.3f px" % (worst, pp))
assert est["format"] == "eigcal-calibration" and est["fit"]["degree"] == 3
assert "std" in est and est["std"]["f"] > 0 and len(est["r_theta"]) > 90
assert worst < 0.3 and pp < 0.3, "too far from the truth"
PY

# 2. Malformed inputs: exit 1, the line number in the message, no output file.
check_bad() {
    name=$1; want=$2
    rm -f "$T/out.json"
    "$BIN/eigcal-calibrate" "$T/$name" -o "$T/out.json" --quiet 2>"$T/err"; rc=$?
    [ "$rc" -eq 1 ] || fail "$name: exit $rc, wanted 1"
    grep -q "$want" "$T/err" || { cat "$T/err"; fail "$name: message lacks '$want'"; }
    [ ! -e "$T/out.json" ] || fail "$name: an output file was left"
    ls "$T" | grep -q 'out.json.tmp' && fail "$name: a temporary file was left"
    return 0
}
head -n 20 examples/stereo640_noisy.lines > "$T/trunc.lines"
check_bad trunc.lines "trunc.lines:"
printf 'eigcal-lines 1\nimage 640 480\nline -1 3\n1 2\nnan 3\n4 5\n' > "$T/nan.lines"
check_bad nan.lines "nan.lines:5"
printf 'eigcal-lines 1\nimage 640 480\ngroup 1\northo 1 7\n' > "$T/ortho.lines"
check_bad ortho.lines "ortho.lines:4"
printf 'eigcal-lines 1\nimage 640 480\ngroup 1\ngroup 1\n' > "$T/dup.lines"
check_bad dup.lines "dup.lines:4"
printf 'eigcal-lines 1\nimage 640 480\nline 3 3\n1 2\n3 4\n5 6\n' > "$T/unk.lines"
check_bad unk.lines "unk.lines:3"
printf 'eigcal-lines 1\nimage 640 480\nline -1 3\n1 2\n3 4x\n5 6\n' > "$T/num.lines"
check_bad num.lines "num.lines:5"
printf 'not a lines file\n' > "$T/hdr.lines"
check_bad hdr.lines "hdr.lines:1"
check_bad missing.lines "missing.lines"

# 3. Collinearity alone from a far-off start, where the paper's Hessian has a negative
#    diagonal entry: the damped step must still move (it once stalled with no step taken).
#    The fit it reaches is the drift of the paper's section 7.4 (f about 1600 for 148), so
#    it is refused (exit 1, no file); --allow-degenerate writes it, converged and marked,
#    with the spurious-solution warning.
#    (EIGCAL_QUICK: every third point of each line, the same drift in a third of the time)
conly_in=examples/stereo640_noisy.lines
if [ -n "${EIGCAL_QUICK:-}" ]; then
    conly_in=$T/thin.lines
    awk '/^line /{ print $1, $2, int(($3 + 2) / 3); i = 0; next }
         /^[-0-9]/{ if (i++ % 3 == 0) print; next } { print }' examples/stereo640_noisy.lines > "$conly_in"
fi
"$BIN/eigcal-calibrate" "$conly_in" -o "$T/conly.json" --constraints c --degree 8 --fov-guess 230 --quiet 2>"$T/err"; rc=$?
[ "$rc" -eq 1 ] || { cat "$T/err"; fail "collinearity-only fit: exit $rc, wanted 1"; }
grep -q "the fit ran away: f went from" "$T/err" || { cat "$T/err"; fail "no run-away message"; }
[ ! -e "$T/conly.json" ] || fail "a refused fit left a file"
"$BIN/eigcal-calibrate" "$conly_in" -o "$T/conly.json" --constraints c --degree 8 --fov-guess 230 --allow-degenerate --quiet 2>"$T/err" || { cat "$T/err"; fail "collinearity-only fit with --allow-degenerate exited $?"; }
grep -q "no orthogonality constraint" "$T/err" || fail "no spurious-solution warning"
python3 -c "
import json,sys; d=json.load(open(sys.argv[1]))
assert d['fit']['stop']=='converged', d['fit']['stop']
assert d['fit']['degenerate'] is True and 'ran away' in d['fit']['degenerate_reason'], d['fit']
assert any('--allow-degenerate' in w for w in d['warnings'])" "$T/conly.json" || fail "collinearity-only fit not converged or not marked degenerate"

# 4. Usage errors exit 2.
"$BIN/eigcal-calibrate" 2>/dev/null; [ $? -eq 2 ] || fail "no arguments: wanted exit 2"
"$BIN/eigcal-calibrate" examples/stereo640_noisy.lines -o "$T/x.json" --degree 99 2>/dev/null; [ $? -eq 2 ] || fail "bad degree: wanted exit 2"
"$BIN/eigcal-calibrate" --help >/dev/null || fail "--help"
echo "calibrate e2e: ok"
