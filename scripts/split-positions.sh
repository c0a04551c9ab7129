#!/bin/sh
# Split a lines file by camera position, to calibrate on some positions and validate on the
# others (docs/validate.md):
#   sh scripts/split-positions.sh LINES LIST TRAIN HELD
# LIST is a comma-separated list of positions (the "position=P" attribute of the groups)
# that go to HELD; every other line goes to TRAIN (lines of no group or no position too).
# An orthogonal pair is kept where both its groups go. Comments are dropped. Exit 1 (and no
# output) when LINES cannot be read or either part would be empty.
set -eu
if [ $# -ne 4 ]; then
    echo "usage: split-positions.sh LINES LIST TRAIN HELD   (LIST: positions for HELD, e.g. 7,8,9)" >&2
    exit 2
fi
in=$1 list=$2 train=$3 held=$4
case $list in
    *[!0-9,]* | "" ) echo "split-positions.sh: error: LIST must be positions like 7,8,9, not '$list'" >&2; exit 2 ;;
esac
[ -r "$in" ] || { echo "split-positions.sh: error: cannot read $in" >&2; exit 1; }
tt="$train.tmp$$" th="$held.tmp$$"
trap 'rm -f "$tt" "$th"' EXIT
awk -v list="$list" -v T="$tt" -v H="$th" '
BEGIN { n = split(list, p, ","); for (i = 1; i <= n; i++) if (p[i] != "") want[p[i] + 0] = 1 }
{ sub(/#.*/, ""); sub(/\r$/, "") }
NF == 0 { next }
rows > 0 { print > out; rows--; next }
$1 == "eigcal-lines" || $1 == "image" { print > T; print > H; next }
$1 == "group" {
    pos = -1
    for (i = 3; i <= NF; i++) if ($i ~ /^position=[0-9]+$/) { pos = substr($i, 10) + 0 }
    side[$2] = (pos >= 0 && (pos in want)) ? H : T
    print > side[$2]; next
}
$1 == "ortho" { if (side[$2] == side[$3]) print > side[$2]; next }
$1 == "line" {
    out = ($2 in side) ? side[$2] : T
    rows = $3; print > out
    if (out == H) nh++; else nt++
    next
}
{ print "split-positions.sh: error: unexpected record: " $0 > "/dev/stderr"; exit 1 }
END { if (!nh || !nt) { print "split-positions.sh: error: a part would have no lines (" nt + 0 " to train, " nh + 0 " held out): check LIST" > "/dev/stderr"; exit 1 } }
' "$in"
mv "$tt" "$train"
mv "$th" "$held"
trap - EXIT
echo "split-positions.sh: $(grep -c '^line' "$train") lines to $train, $(grep -c '^line' "$held") held out in $held"
