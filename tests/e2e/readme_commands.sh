#!/bin/sh
# End to end: every command of the README and docs/ runs as written from a fresh clone.
#
# The commands are the fenced blocks whose info string is `sh` (```sh) in README.md and
# docs/*.md; blocks of other kinds (text, c, python, ...) are output or code, not commands.
# A block that needs hardware or takes minutes is marked on the line just before its opening
# fence with
#     <!-- doc-test: skip REASON -->
# (invisible in the rendered page; REASON says why) and is the only kind never run. A block
# that takes more than a few seconds is marked `<!-- doc-test: long REASON -->` and runs
# only with EIGCAL_LONG=1 (make test-long). An unmarked block may not run make (that is
# minutes of building in the copy): such a block must be marked.
# The copy is what a clone holds: the tracked files (and new ones not yet committed) with
# the modes git records, plus build/ pointing at the build under test (the README's first
# step is `make`). Each document's blocks run in order in one copy (a later block may use
# the files an earlier one wrote), each under `sh -e`; a failing block fails the test with
# its text and output. Also: no file names a DESIGN.md the tree does not hold, and every
# docs/NAME.md a document names exists.
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir readme
ROOT=$(pwd)
case "$BUILD" in /*) BUILD_ABS=$BUILD ;; *) BUILD_ABS=$ROOT/$BUILD ;; esac
[ -x "$BUILD_ABS/bin/eigcal-calibrate" ] || fail "no tools in $BUILD_ABS/bin (run make all)"

# the files of a clone, with their modes
copy_tree() {
    dst=$1
    mkdir -p "$dst"
    if git -C "$ROOT" rev-parse --is-inside-work-tree > /dev/null 2>&1; then
        git -C "$ROOT" ls-files --cached --others --exclude-standard -z \
            | (cd "$ROOT" && xargs -0 sh -c 'for f; do [ -f "$f" ] && printf "%s\n" "$f"; done' sh) \
            > "$T/files"
        (cd "$ROOT" && tar -cf - -T "$T/files") | (cd "$dst" && tar -xf -)
        find "$dst" -type f -exec chmod 644 {} +
        git -C "$ROOT" ls-files -s | awk '$1 == "100755" { sub(/^[^\t]*\t/, ""); print }' \
            | (cd "$dst" && while read -r path; do [ -f "$path" ] && chmod 755 "$path"; done)
    else
        (cd "$ROOT" && tar --exclude='./build*' --exclude=./demo-out -cf - .) | (cd "$dst" && tar -xf -)
    fi
    rm -rf "$dst/build"
    ln -s "$BUILD_ABS" "$dst/build"
}

# the sh blocks of a document as $T/blocks/DOC.N.sh, and the skipped ones as .skip
extract() {
    awk -v out="$T/blocks/$2" -v long="${EIGCAL_LONG:-0}" '
        /^[[:space:]]*<!-- doc-test: skip/ { skip = 1; next }
        /^[[:space:]]*<!-- doc-test: long/ { skip = long ? 0 : 2; next }
        !inb && /^[[:space:]]*```/ {
            info = $0; sub(/^[[:space:]]*```/, "", info); sub(/[[:space:]].*$/, "", info)
            inb = 1; n++
            if (info == "sh") { run = 1; f = out "." n (skip == 1 ? ".skip" : skip == 2 ? ".long" : ".sh") }
            else run = 0
            skip = 0; next
        }
        inb && /^[[:space:]]*```[[:space:]]*$/ { inb = 0; if (run) close(f); run = 0; next }
        inb && run { line = $0; sub(/^  /, "", line); print line > f; next }
        !inb && NF { skip = 0 }
    ' "$1"
}

mkdir -p "$T/blocks"
ran=0 skipped=0 long=0
for doc in README.md docs/*.md; do
    name=$(basename "$doc" .md)
    extract "$doc" "$name"
    ls "$T/blocks/$name".* > /dev/null 2>&1 || continue
    rm -rf "$T/clone"
    copy_tree "$T/clone"
    for b in $(ls "$T/blocks/$name".* | sort -t. -k2,2n); do
        case "$b" in
        *.skip) skipped=$((skipped + 1)); continue ;;
        *.long) long=$((long + 1)); continue ;;
        esac
        ! grep -q '^[[:space:]]*make\b' "$b" \
            || fail "a block of $doc runs make: mark it <!-- doc-test: skip ... --> or long"
        if ! (cd "$T/clone" && sh -e "$b") > "$T/log" 2>&1; then
            echo "--- $doc, block:" >&2; cat "$b" >&2
            echo "--- its output:" >&2; tail -n 20 "$T/log" >&2
            fail "a command of $doc does not run as written"
        fi
        ran=$((ran + 1))
    done
done
[ "$ran" -ge 5 ] || fail "only $ran blocks ran: is the extraction broken?"

# references: DESIGN.md only if the tree has one; docs/NAME.md that exist
if [ ! -f DESIGN.md ]; then
    hits=$(grep -rIl 'DESIGN\.md' README.md docs include src tools tests scripts python \
        firmware_examples Makefile 2>/dev/null | grep -v '^tests/e2e/readme_commands.sh$' || true)
    [ -z "$hits" ] || fail "these files point to a DESIGN.md the tree does not hold: $hits"
fi
for ref in $(grep -rhoI 'docs/[a-z0-9-]*\.md' README.md docs src include tools python | sort -u); do
    [ -f "$ref" ] || fail "$ref is named but does not exist"
done
echo "readme_commands: $ran blocks ran, $skipped skipped (doc-test: skip), $long long ones" \
     "left to EIGCAL_LONG=1"
