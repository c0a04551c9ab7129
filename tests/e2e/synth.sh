#!/bin/sh
# End to end: eigcal-synth renders a session folder (session.txt, frames, true_lens.json);
# a non-empty output is refused unless --force; usage errors exit 2.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir synth

# 1. default lens, 3 positions x (white, black, 4 angles) = 18 frames
"$BIN/eigcal-synth" --size 320x240 --positions 3 --seed 5 -o "$T/s1" > "$T/out1.txt"
cat "$T/out1.txt"
[ -f "$T/s1/session.txt" ] || fail "no session.txt"
[ "$(head -n 1 "$T/s1/session.txt")" = "eigcal-session 1" ] || fail "bad header line"
grep -qx "image 320 240" "$T/s1/session.txt" || fail "bad image line"
n=$(grep -c '^frame ' "$T/s1/session.txt")
[ "$n" -eq 18 ] || fail "expected 18 frame lines, got $n"
grep -qx "frame position=0 pattern=white file=p000_white.png" "$T/s1/session.txt" || fail "no white frame line"
grep -qx "frame position=2 pattern=stripes angle=135 file=p002_a135.png" "$T/s1/session.txt" || fail "no a135 frame line"
npng=$(ls "$T/s1" | grep -c '\.png$')
[ "$npng" -eq 18 ] || fail "expected 18 PNG files, got $npng"
for f in $(sed -n 's/.* file=\([^ ]*\).*/\1/p' "$T/s1/session.txt"); do
    [ -s "$T/s1/$f" ] || fail "frame $f missing or empty"
    head -c 8 "$T/s1/$f" | od -An -tx1 | tr -d ' \n' | grep -q '^89504e470d0a1a0a$' || fail "$f is not a PNG"
done
grep -q '"projection": "stereographic"' "$T/s1/true_lens.json" || fail "true_lens.json has no model"
ls "$T" | grep -q tmp && fail "temporary folder left behind"

# 2. same seed, same frames (deterministic)
"$BIN/eigcal-synth" --size 320x240 --positions 3 --seed 5 -o "$T/s2" > /dev/null
cmp -s "$T/s1/p001_a045.png" "$T/s2/p001_a045.png" || fail "same seed gave different frames"

# 3. options: no white/black, 16 bits, two angles, a projection lens
"$BIN/eigcal-synth" --size 200x150 --positions 2 --angles 0,90 --no-white-black --bits 16 \
    --base equidistant --circle-fov 190 --no-clutter --noise 0 -o "$T/s3/" > /dev/null
n=$(grep -c '^frame ' "$T/s3/session.txt")
[ "$n" -eq 4 ] || fail "expected 4 frame lines, got $n"
grep -q 'pattern=white' "$T/s3/session.txt" && fail "white frame despite --no-white-black"
# PNG IHDR byte 24 is the bit depth
depth=$(od -An -tu1 -j24 -N1 "$T/s3/p000_a000.png" | tr -d ' ')
[ "$depth" -eq 16 ] || fail "expected a 16-bit PNG, got depth $depth"
grep -q '"projection": "equidistant"' "$T/s3/true_lens.json" || fail "wrong lens saved"

# 4. --lens reads a calibration file (the saved true lens)
"$BIN/eigcal-synth" --lens "$T/s1/true_lens.json" --positions 1 --angles 30 -o "$T/s4" > /dev/null
grep -qx "image 320 240" "$T/s4/session.txt" || fail "--lens did not take the file's image size"

# 5. a non-empty output folder is refused (exit 2) and left alone; --force replaces it
set +e
"$BIN/eigcal-synth" --size 320x240 --positions 1 -o "$T/s1" 2> "$T/err5.txt"; rc=$?
set -e
[ "$rc" -eq 2 ] || fail "non-empty output: exit $rc, expected 2"
grep -q "eigcal-synth: error: .*not empty.*--force" "$T/err5.txt" || fail "unhelpful message: $(cat "$T/err5.txt")"
[ "$(grep -c '^frame ' "$T/s1/session.txt")" -eq 18 ] || fail "refused run touched the folder"
"$BIN/eigcal-synth" --size 320x240 --positions 1 --force -o "$T/s1" > /dev/null
[ "$(grep -c '^frame ' "$T/s1/session.txt")" -eq 6 ] || fail "--force did not replace the session"
[ ! -f "$T/s1/p002_white.png" ] || fail "--force left old frames behind"
ls "$T" | grep -q -e tmp -e old && fail "temporary folder left behind after --force"

# 6. usage errors exit 2, --help exits 0
for args in "" "--bogus -o $T/x" "--bits 12 -o $T/x" "--size 10 -o $T/x" "--circle-fov 100 -o $T/x" \
            "--base fisheye -o $T/x" "--angles 0,0 -o $T/x" "--base perspective --circle-fov 200 -o $T/x"; do
    set +e
    # shellcheck disable=SC2086
    "$BIN/eigcal-synth" $args 2> "$T/err6.txt"; rc=$?
    set -e
    [ "$rc" -eq 2 ] || fail "'$args': exit $rc, expected 2"
    grep -q "^eigcal-synth: error: " "$T/err6.txt" || fail "'$args': no error message"
done
[ ! -e "$T/x" ] || fail "a failed run created its output"
"$BIN/eigcal-synth" --help | grep -q "Usage: eigcal-synth" || fail "--help"
echo "synth e2e: ok"
