#!/bin/sh
# End-to-end: the diagnostics of eigcal-calibrate on the real checkerboard set
# tests/data/fisheye1.lines (a board whose rows meet its columns at about 90.17 degrees;
# see tests/data/fisheye1.README.md): the skew is named, the default robust treatment of the
# pairs moves the centre toward the free-board reference (543.578, 377.879) of that README,
# the resampled std of r(55 deg) of the plain fit is several times the analytic one, the
# JSON carries the new sections, --no-resample leaves them null, and the report marks the
# extrapolated range.
set -u
. "$(dirname "$0")/lib.sh"
e2e_tmpdir calibrate-diagnose
D=tests/data/fisheye1.lines

"$BIN/eigcal-calibrate" "$D" -o "$T/robust.json" --report "$T/rep" --quiet 2>"$T/robust.err" ||
    fail "calibrate (default) exited $?"
"$BIN/eigcal-calibrate" "$D" -o "$T/plain.json" --robust-ortho plain --quiet 2>"$T/plain.err" ||
    fail "calibrate --robust-ortho plain exited $?"
"$BIN/eigcal-calibrate" "$D" -o "$T/nors.json" --no-resample --quiet 2>/dev/null ||
    fail "calibrate --no-resample exited $?"
grep -q "degrees of skew" "$T/robust.err" || fail "the skew is not named on stderr"
grep -q "extrapolated" "$T/rep/report.txt" || fail "report.txt does not mark the extrapolated range"
grep -q "std resampled" "$T/rep/report.txt" || fail "report.txt has no resampled std"
grep -q "disagree by more than 2x" "$T/rep/report.txt" || fail "report.txt does not say the estimates disagree"

python3 - "$T/robust.json" "$T/plain.json" "$T/nors.json" <<'PY' || fail "diagnostics"
import json, math, re, sys
rob, pla, nor = (json.load(open(p)) for p in sys.argv[1:4])
ref = (543.578, 377.879)
def d(c): return math.hypot(c["model"]["u0"] - ref[0], c["model"]["v0"] - ref[1])
def row(c, t): return [r for r in c["r_theta"] if r[0] == t][0]
sk = [w for w in rob["warnings"] if "degrees of skew" in w]
assert sk, "no skew warning"
size = float(re.search(r"about ([0-9.]+) degrees of skew", sk[0]).group(1))
print("skew: %s; fit.skew_deg %.4f +- %.4f" % (sk[0], rob["fit"]["skew_deg"], rob["fit"]["skew_se_deg"]))
assert 0.16 <= size <= 0.20 and 0.16 <= rob["fit"]["skew_deg"] <= 0.20
assert rob["fit"]["ortho"] == "common-skew" and pla["fit"]["ortho"] == "plain"
cs = rob["consistency"]
print("ratios J1 %.2f J2 %.2f J3 %.1f, sigma %.3f px" % (cs["J1"]["ratio"], cs["J2"]["ratio"], cs["J3"]["ratio"], cs["sigma_px"]))
assert cs["J3"]["ratio"] > 50 and cs["J2"]["ratio"] < 3
for k in ("cost", "dof", "leverage", "expected", "ratio"):
    assert k in cs["J3"]
print("centre plain %.3f %.3f (%.3f px from the reference), robust %.3f %.3f (%.3f px)" % (
    pla["model"]["u0"], pla["model"]["v0"], d(pla), rob["model"]["u0"], rob["model"]["v0"], d(rob)))
assert d(rob) < 0.5 * d(pla) and d(rob) < 0.2
a, s = row(pla, 55.0)[2], row(pla, 55.0)[3]
ar, sr = row(rob, 55.0)[2], row(rob, 55.0)[3]
print("r(55) std plain: analytic %.3f resampled %.3f; robust: analytic %.3f resampled %.3f" % (a, s, ar, sr))
assert s > 3 * a and sr >= 0
assert pla["resampled"] == {"unit": "position", "n": 15, "failed": 0}
for c in (rob, pla):
    assert set(c["std_resampled"]) == set(c["std"]) and len(c["std_resampled"]["a"]) == len(c["std"]["a"])
    assert all(len(r) == 5 for r in c["r_theta"])
    tmax = c["coverage"]["theta_max_deg"]
    assert all(r[4] == (r[0] > tmax or r[0] < c["coverage"]["theta_min_deg"]) for r in c["r_theta"])
    assert all(r[3] is None or r[3] >= 0 for r in c["r_theta"])
assert len(rob["bow"]["positions"]) == 15
assert nor["resampled"]["unit"] == "skipped" and "std_resampled" not in nor
assert all(r[3] is None for r in nor["r_theta"])
PY
echo "calibrate_diagnose: ok"
