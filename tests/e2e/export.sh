#!/bin/sh
# End to end: eigcal-export writes OpenCV and ROS YAML for a calibration, prints the fit error
# per theta range and the 90-degree limit; usage errors exit 2, bad data 1, no partial file.
# With OpenCV installed, cv::FileStorage reads the file and cv::fisheye::projectPoints
# reproduces the lens (r = 2 f tan(theta/2)) within 0.05 px up to 85 degrees.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir export

cat > "$T/calib.json" <<'EOF'
{"format":"eigcal-calibration","version":1,"image":{"width":1280,"height":800},
 "model":{"projection":"stereographic","f0":300,"u0":640.5,"v0":399.25,"f":330,"a":[]},
 "coverage":{"theta_min_deg":1.0,"theta_max_deg":97.0}}
EOF

# 1. help and usage errors
"$BIN/eigcal-export" --help | grep -q "Usage: eigcal-export" || fail "no help"
set +e
"$BIN/eigcal-export" "$T/calib.json" -o "$T/x.yaml" 2> "$T/err"; rc=$?
[ "$rc" -eq 2 ] || fail "missing --format: exit $rc, expected 2"
grep -q "eigcal-export: error:" "$T/err" || fail "no error line"
"$BIN/eigcal-export" "$T/calib.json" --format matlab -o "$T/x.yaml" 2>/dev/null; rc=$?
[ "$rc" -eq 2 ] || fail "bad --format: exit $rc, expected 2"
"$BIN/eigcal-export" "$T/calib.json" --format opencv 2>/dev/null; rc=$?
[ "$rc" -eq 2 ] || fail "missing -o: exit $rc, expected 2"
echo '{"format":"eigcal-calibration"}' > "$T/bad.json"
"$BIN/eigcal-export" "$T/bad.json" --format ros -o "$T/bad.yaml" 2> "$T/err"; rc=$?
[ "$rc" -eq 1 ] || fail "bad calibration: exit $rc, expected 1"
[ -e "$T/bad.yaml" ] && fail "output written for a bad calibration"
"$BIN/eigcal-export" "$T/calib.json" --format ros -o "$T/nodir/x.yaml" 2>/dev/null; rc=$?
[ "$rc" -eq 1 ] || fail "unwritable output: exit $rc, expected 1"
set -e

# 2. OpenCV
"$BIN/eigcal-export" "$T/calib.json" --format opencv -o "$T/cv.yaml" > "$T/out.txt"
cat "$T/out.txt"
[ "$(head -n 1 "$T/cv.yaml")" = "%YAML:1.0" ] || fail "no %YAML:1.0 line"
grep -q "^camera_matrix: !!opencv-matrix" "$T/cv.yaml" || fail "no camera_matrix"
grep -q "^distortion_coefficients: !!opencv-matrix" "$T/cv.yaml" || fail "no distortion_coefficients"
for r in " 0-30 deg: max" "30-60 deg: max" "60-90 deg: max" "beyond 90 deg (90-97.0 deg"; do
    grep -q -- "$r" "$T/out.txt" || fail "no fit error line '$r'"
done
grep -q "holds below 90 deg only" "$T/out.txt" || fail "no validity statement"
grep -q "covered 97.0 deg" "$T/out.txt" || fail "coverage not used"
# error below 60 degrees is small for a stereographic lens
e=$(sed -n 's/.*30-60 deg: max \([0-9.e+-]*\) px.*/\1/p' "$T/out.txt")
awk -v e="$e" 'BEGIN { exit !(e < 0.01) }' || fail "30-60 deg error $e px too large"

# 3. ROS
"$BIN/eigcal-export" "$T/calib.json" --format ros --camera-name front -o "$T/ros.yaml" > /dev/null
grep -qx "distortion_model: equidistant" "$T/ros.yaml" || fail "no equidistant model"
grep -q "^D: \[ .*, .*, .*, .* \]$" "$T/ros.yaml" || fail "no D list of 4"
grep -qx "camera_name: front" "$T/ros.yaml" || fail "no camera name"
d_ros=$(sed -n 's/^D: \[ \(.*\) \]$/\1/p' "$T/ros.yaml")
d_cv=$(sed -n '/^distortion_coefficients/,/data/ s/^   data: \[ \(.*\) \]$/\1/p' "$T/cv.yaml")
[ "$d_ros" = "$d_cv" ] || fail "ROS D ($d_ros) differs from OpenCV ($d_cv)"
ls "$T" | grep -q tmp && fail "temporary file left behind"
# a YAML parser reads the ROS file (camera_info_manager uses yaml-cpp), when python3-yaml is there
if python3 -c 'import yaml' 2> /dev/null; then
    python3 - "$T/ros.yaml" <<'PY' || fail "the ROS file does not parse as the expected YAML"
import sys, yaml
d = yaml.safe_load(open(sys.argv[1]))
assert d["distortion_model"] == "equidistant"
assert len(d["D"]) == 4 and d["D"] == d["distortion_coefficients"]["data"]
assert d["K"] == d["camera_matrix"]["data"] and len(d["K"]) == 9 and d["K"][8] == 1.0
assert abs(d["K"][0] - 330.0) < 5.0 and d["K"][2] == 640.5 and d["K"][5] == 399.25
assert len(d["P"]) == 12 and d["image_width"] == 1280 and d["height"] == 800
PY
fi

# 4. OpenCV reads it and reproduces the lens
if command -v pkg-config > /dev/null && pkg-config --exists opencv4 && command -v c++ > /dev/null; then
    cat > "$T/check.cpp" <<'EOF'
#include <opencv2/core.hpp>
#include <opencv2/calib3d.hpp>
#include <cmath>
#include <cstdio>
int main(int argc, char **argv)
{
    cv::FileStorage fs(argv[1], cv::FileStorage::READ);
    cv::Mat K, D;
    fs["camera_matrix"] >> K;
    fs["distortion_coefficients"] >> D;
    if (K.rows != 3 || K.cols != 3 || D.total() != 4) { std::printf("bad matrices\n"); return 1; }
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (int d = 5; d <= 85; d += 5) {
        double t = d * M_PI / 180.0;
        obj.push_back(cv::Point3d(std::sin(t), 0.0, std::cos(t)));
    }
    cv::fisheye::projectPoints(obj, img, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D);
    double worst = 0.0;
    for (size_t i = 0; i < img.size(); i++) {
        double t = (5.0 + 5.0 * i) * M_PI / 180.0;
        double r = img[i].x - 640.5, want = 2.0 * 330.0 * std::tan(t / 2.0);
        worst = std::max(worst, std::fabs(r - want) + std::fabs(img[i].y - 399.25));
    }
    std::printf("cv::fisheye::projectPoints vs eigcal lens, 5-85 deg: max %.4g px\n", worst);
    return worst < 0.05 ? 0 : 1;
}
EOF
    c++ -O1 -o "$T/check" "$T/check.cpp" $(pkg-config --cflags --libs opencv4) || fail "OpenCV check did not build"
    "$T/check" "$T/cv.yaml" || fail "OpenCV does not reproduce the lens from the YAML"
else
    echo "OpenCV not installed: skipping the cv::FileStorage read-back"
fi
echo "export: all checks passed"
