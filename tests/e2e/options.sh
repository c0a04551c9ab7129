#!/bin/sh
# The option conventions of the tools (README "Renamed options"): an old spelling still works,
# gives the same result as the new one and says so in one line on stderr, and is not in the
# help; an option that does not apply to the chosen mode is a usage error (exit 2) naming the
# option and the mode, and writes nothing.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir options
CAL=examples/stereo640_true.json
LINES=examples/stereo640_noisy.lines

# 1. eigcal-synth: --projection/--fov are --base/--circle-fov
small="--size 80x60 --positions 1 --angles 0 --supersample 1 --no-clutter"
# shellcheck disable=SC2086
"$BIN/eigcal-synth" $small --projection equidistant --fov 190 -o "$T/old" >/dev/null 2>"$T/old.err" ||
    fail "synth with the old spellings: exit $?"
# shellcheck disable=SC2086
"$BIN/eigcal-synth" $small --base equidistant --circle-fov 190 -o "$T/new" >/dev/null 2>"$T/new.err" ||
    fail "synth with the new spellings: exit $?"
for f in session.txt true_lens.json p000_a000.png; do
    cmp -s "$T/old/$f" "$T/new/$f" || fail "synth: $f differs between the old and new spellings"
done
[ "$(wc -l <"$T/old.err")" -eq 2 ] || fail "synth: expected 2 deprecation lines: $(cat "$T/old.err")"
grep -q -- "--projection is deprecated; use --base" "$T/old.err" || fail "synth: no --projection note"
grep -q -- "--fov is deprecated; use --circle-fov" "$T/old.err" || fail "synth: no --fov note"
[ ! -s "$T/new.err" ] || fail "synth: the new spellings printed: $(cat "$T/new.err")"

# 2. eigcal-calibrate: --projection/--fov are --base/--fov-guess (same file, bit for bit)
fit="--degree 2 --no-resample -q"
# shellcheck disable=SC2086
"$BIN/eigcal-calibrate" "$LINES" $fit --projection stereographic --fov 200 -o "$T/c_old.json" \
    2>"$T/c_old.err" || fail "calibrate with the old spellings: exit $?"
# shellcheck disable=SC2086
"$BIN/eigcal-calibrate" "$LINES" $fit --base stereographic --fov-guess 200 -o "$T/c_new.json" \
    2>"$T/c_new.err" || fail "calibrate with the new spellings: exit $?"
cmp -s "$T/c_old.json" "$T/c_new.json" || fail "calibrate: the old and new spellings differ"
grep -q -- "--fov is deprecated; use --fov-guess" "$T/c_old.err" || fail "calibrate: no --fov note"
grep -q deprecated "$T/c_new.err" && fail "calibrate: the new spellings were called deprecated"
grep -q "^eigcal-calibrate: wrote" "$T/c_new.err" && fail "calibrate -q still printed its progress"

# 3. the help names only the new spellings
for t in synth calibrate capture; do
    "$BIN/eigcal-$t" --help >"$T/help.txt"
    grep -Eq -- '(^| )--(fov|projection)( |,|$)' "$T/help.txt" && fail "eigcal-$t --help lists --fov or --projection"
done
"$BIN/eigcal-capture" --help | grep -q -- "--format" && fail "eigcal-capture --help lists --format"
"$BIN/eigcal-capture" --help | grep -q -- "--pixel-format FOURCC" || fail "eigcal-capture --help lacks --pixel-format"

# 4. options of another mode: exit 2, the option and the mode named, nothing written
mode_error() { # OPTION MODE TOOL ARGS...: the run must be refused naming OPTION and MODE
    opt=$1 mode=$2; shift 2
    rc=0
    "$@" >/dev/null 2>"$T/mode.err" || rc=$?
    [ "$rc" -eq 2 ] || fail "$*: exit $rc, expected 2"
    grep -q -- "error: .*$opt.*$mode" "$T/mode.err" || fail "$*: the message does not name $opt and $mode: $(cat "$T/mode.err")"
    [ ! -e "$T/out" ] || fail "$*: wrote an output"
}
mode_error --mesh-log2 "--format float" "$BIN/eigcal-lut" "$CAL" --format float --mesh-log2 3 -o "$T/out"
mode_error --mesh-log2 "--format dw100" "$BIN/eigcal-lut" "$CAL" --format dw100 --mesh-log2 3 -o "$T/out"
mode_error --name "--binary" "$BIN/eigcal-lut" "$CAL" --binary --name cam -o "$T/out"
mode_error "--fov or --focal" "not both" "$BIN/eigcal-lut" "$CAL" --fov 90 --focal 300 -o "$T/out"
mode_error "--fov or --focal" "not both" "$BIN/eigcal-rectify" --fov 90 --focal 300 "$CAL" in.png "$T/out"
mode_error --camera-name "--format ros only" "$BIN/eigcal-export" "$CAL" --format opencv --camera-name c -o "$T/out"
mode_error --robust-ortho "--constraints c or cp" "$BIN/eigcal-calibrate" "$LINES" --constraints cp --robust-ortho skew -o "$T/out"
mode_error --circle-fov "the default lens" "$BIN/eigcal-synth" --circle-fov 190 -o "$T/out"
mode_error --screen "--display fb" "$BIN/eigcal-capture" --display fb:/dev/fb0 --screen 800x600 -o "$T/out"
mode_error --coverage "--no-feedback" "$BIN/eigcal-capture" --display none --no-feedback --coverage "$T/c.png" -o "$T/out"
echo "options e2e: ok"
