#!/bin/sh
# eigcal-test: serial (a headless Chromium and the fake camera run on the wall clock)
# End to end: eigcal-capture --display http:ADDR:PORT with a real headless Chromium opening
# the printed URL. The fake camera (tests/shim/fakecam.c) films what the page reports it
# painted: tests/shim/fakepage.c takes the canvas read-back the page sends with each
# "painted" report off the server's socket and puts exactly those pixels on the fake
# screen. Nothing is screenshot and nothing tells the fake what the server meant to show,
# so a page that paints nothing, or the wrong thing, gives frames the capture rejects.
# Checked: bad addresses, a port in use, no browser within the wait (exit 1, clear
# messages, no session folder); requests without the token get 403 and the socket is bound
# to the address given only; the browser closed and opened again mid-run (the position is
# taken again); the session extracts and calibrates to the fake lens as the fbdev one does
# (tests/e2e/capture.sh).
set -eu
. "$(dirname "$0")/lib.sh"
e2e_tmpdir capture-http
SHIM=$(cd "$BUILD/tests" && pwd)/libfakecam.so
PAGE=$(cd "$BUILD/tests" && pwd)/libfakepage.so
[ -f "$SHIM" ] && [ -f "$PAGE" ] || fail "no $SHIM or $PAGE (make $BUILD/tests/libfakecam.so $BUILD/tests/libfakepage.so)"
for v in $(env | sed -n 's/^\(EIGCAL_FAKECAM_[A-Z_]*\)=.*/\1/p'); do unset "$v"; done
ASAN=$(ldd "$BIN/eigcal-capture" 2>/dev/null | sed -n 's/.*libasan[^ ]* => \([^ ]*\) .*/\1/p' | head -n 1)
PRELOAD="$SHIM $PAGE"
[ -n "$ASAN" ] && PRELOAD="$ASAN $PRELOAD"
export EIGCAL_FAKECAM_FPS=60
LENS=stereographic:150:322.5:237.5:125
cap() { LD_PRELOAD="$PRELOAD" EIGCAL_FAKECAM_LENS=$LENS timeout 120 "$BIN/eigcal-capture" --warmup 0.2 "$@"; }
start=$(date +%s)
CHROMIUM=$(command -v chromium || command -v chromium-browser || true)
# One headless browser (new headless mode; the throttling of background pages off: no
# window is ever in front), started first so its start-up overlaps the errors checks; the
# page is opened and closed as a tab through the DevTools HTTP endpoints (/json/new,
# /json/close), which is what closing and reopening it in a real browser does.
if [ -n "$CHROMIUM" ]; then
    # (its own process group: the wrapper script, the browser and its helper processes all
    # stop at exit, before the profile folder is removed)
    setsid "$CHROMIUM" --headless=new --no-sandbox --disable-gpu --no-first-run \
        --no-default-browser-check --disable-background-timer-throttling \
        --disable-renderer-backgrounding --disable-backgrounding-occluded-windows \
        --disable-extensions --user-data-dir="$T/prof" --remote-debugging-address=127.0.0.1 \
        --remote-debugging-port=0 --window-size=640,400 about:blank > "$T/chromium.log" 2>&1 &
    bpid=$!
    stop_browser() { # (under set -e: nothing here may fail)
        kill -s TERM -- "-$bpid" 2>/dev/null || true
        wait "$bpid" 2>/dev/null || true
        i=0
        while kill -0 -- "-$bpid" 2>/dev/null && [ "$i" -lt 50 ]; do sleep 0.1; i=$((i + 1)); done
        kill -s KILL -- "-$bpid" 2>/dev/null || true
        # a helper process may still be writing the profile for a moment
        i=0
        until rm -rf "$T" 2>/dev/null || [ "$i" -ge 20 ]; do sleep 0.2; i=$((i + 1)); done
    }
    trap 'st=$?; stop_browser; exit $st' EXIT
fi
devtools() { # PATH: the DevTools endpoint's answer
    curl -s -m 10 -X PUT "http://127.0.0.1:$(head -n 1 "$T/prof/DevToolsActivePort")$1"
}
open_page() { devtools "/json/new?$1" | sed -n 's/^ *"id": *"\([^"]*\)".*/\1/p'; }

# 1. Errors before any browser: exit 2 for a malformed --display, 1 with a clear message for
# an address that is bad or not this machine's, a port in use, and no page within the wait.
set +e
cap --display http:nowhere -o "$T/u" < /dev/null > /dev/null 2> "$T/e1"; rc1=$?
cap --display http:999.1.1.1:8080 --interval 0 -o "$T/u" < /dev/null > /dev/null 2> "$T/e2"; rc2=$?
cap --display http:192.0.2.1:8080 --interval 0 -o "$T/u" < /dev/null > /dev/null 2> "$T/e3"; rc3=$?
set -e
[ "$rc1" -eq 2 ] && grep -q "error: --display http wants http:ADDR:PORT" "$T/e1" || { cat "$T/e1"; fail "malformed http display: exit $rc1"; }
[ "$rc2" -eq 1 ] && grep -q "error: http:999.1.1.1:8080: bad address" "$T/e2" || { cat "$T/e2"; fail "bad address: exit $rc2"; }
[ "$rc3" -eq 1 ] && grep -q "192.0.2.1 is not an address of this machine" "$T/e3" || { cat "$T/e3"; fail "foreign address: exit $rc3"; }
/usr/bin/python3 -c '
import socket, sys, time
s = socket.socket(); s.bind(("127.0.0.1", 0)); s.listen(1)
open(sys.argv[1], "w").write(str(s.getsockname()[1])); time.sleep(30)' "$T/busy" &
busy=$!
i=0; while [ ! -s "$T/busy" ] && [ "$i" -lt 50 ]; do sleep 0.1; i=$((i + 1)); done
set +e
cap --display "http:127.0.0.1:$(cat "$T/busy")" --interval 0 -o "$T/u" < /dev/null > /dev/null 2> "$T/e4"; rc4=$?
cap --display http:127.0.0.1:0 --interval 0 --wait-browser 1 -o "$T/u" < /dev/null > "$T/o5" 2> "$T/e5"; rc5=$?
set -e
kill "$busy" 2>/dev/null || true
[ "$rc4" -eq 1 ] && grep -q "the port is in use" "$T/e4" || { cat "$T/e4"; fail "port in use: exit $rc4"; }
[ "$rc5" -eq 1 ] && grep -q "error: no browser opened the page within 1 s: open http://127.0.0.1:[0-9]*/[0-9a-f]\{32\}/ in a browser" "$T/e5" ||
    { cat "$T/e5"; fail "no browser: exit $rc5"; }
[ -e "$T/u" ] && fail "a failed start left a session folder behind"
echo "ok errors: malformed, bad address, foreign address, port in use, no browser ($(( $(date +%s) - start )) s)"

if [ -z "$CHROMIUM" ]; then
    echo "SKIP: the browser checks need Chromium (Debian package chromium: sh scripts/deps.sh installs it); only the error checks ran"
    exit 0
fi

# 2. The run: positions with an unattended interval; the page is closed during position K
# and opened again. (EIGCAL_QUICK: 3 positions, as few as still calibrate within the
# tolerances below.)
NPOS=6 K=2
[ -n "${EIGCAL_QUICK:-}" ] && NPOS=3 K=1
cap --display http:127.0.0.1:0 --positions $NPOS --interval 0 --period 80 --no-feedback \
    --wait-browser 30 -o "$T/s" < /dev/null > "$T/out" 2> "$T/err" &
cpid=$!
i=0; while ! grep -q '^screen: open http' "$T/out" 2>/dev/null && [ "$i" -lt 100 ]; do sleep 0.1; i=$((i + 1)); done
URL=$(sed -n 's/^screen: open \(http:[^ ]*\) in a browser.*/\1/p' "$T/out")
[ -n "$URL" ] || { kill "$cpid"; cat "$T/out" "$T/err"; fail "no URL printed"; }
HOSTPORT=$(echo "$URL" | sed 's|^http://\([^/]*\)/.*|\1|')
TOKEN=$(echo "$URL" | sed 's|^http://[^/]*/\([0-9a-f]*\)/$|\1|')
echo "$TOKEN" | grep -q '^[0-9a-f]\{32\}$' || fail "no 128-bit token in $URL"
# The token: nothing without it, the page with it.
code() { curl -s -o "$T/body" -w '%{http_code}' "$@"; }
[ "$(code "http://$HOSTPORT/")" = 403 ] || fail "/ without the token was not refused"
[ "$(code "http://$HOSTPORT/0123456789abcdef0123456789abcdef/")" = 403 ] || fail "a wrong token was not refused"
[ "$(code "http://$HOSTPORT/next?pid=x&w=8&h=8&painted=0" -X POST)" = 403 ] || fail "the report endpoint without the token was not refused"
[ "$(code "http://$HOSTPORT/picture?id=1")" = 403 ] || fail "the picture without the token was not refused"
[ "$(code "http://$HOSTPORT/${TOKEN}x/")" = 403 ] || fail "a longer token was accepted"
[ "$(code "$URL")" = 200 ] && grep -q '<canvas' "$T/body" && grep -q 'requestAnimationFrame' "$T/body" ||
    fail "the page with the token was not served"
# Bound to 127.0.0.1 only: another address of this machine (if it has one) refuses.
OTHER=$(hostname -I 2>/dev/null | tr ' ' '\n' | grep -v '^127\.' | grep '^[0-9.]*$' | head -n 1 || true)
if [ -n "$OTHER" ]; then
    PORT=${HOSTPORT##*:}
    c=$(curl -s -m 2 -o /dev/null -w '%{http_code}' "http://$OTHER:$PORT/$TOKEN/" || true)
    [ "$c" = 000 ] || fail "the server answered on $OTHER ($c) though bound to 127.0.0.1"
fi
echo "ok token: 403 without it, the page with it; bound to 127.0.0.1${OTHER:+ (refused on $OTHER)}"
i=0; while [ ! -s "$T/prof/DevToolsActivePort" ] && [ "$i" -lt 300 ]; do sleep 0.1; i=$((i + 1)); done
[ -s "$T/prof/DevToolsActivePort" ] || { kill "$cpid"; cat "$T/chromium.log"; fail "Chromium did not start"; }
tab=$(open_page "$URL")
[ -n "$tab" ] || { kill "$cpid"; fail "Chromium did not open the page"; }
# Once position K-1 is saved, close the page during position K and open it again.
i=0; while ! grep -q "^position $((K - 1)): " "$T/out" && [ "$i" -lt 600 ] && kill -0 "$cpid" 2>/dev/null; do sleep 0.1; i=$((i + 1)); done
sleep 0.4
devtools "/json/close/$tab" > /dev/null
sleep 1.5
tab=$(open_page "$URL")
set +e
wait "$cpid"; rc=$?
set -e
cat "$T/out"
cat "$T/err" >&2
[ "$rc" -eq 0 ] || fail "the capture through the browser failed (exit $rc)"
grep -q '^browser page connected: [0-9]*x[0-9]* device pixels (devicePixelRatio 1)' "$T/out" || fail "no page connection reported"
grep -q '^screen: the browser.s page, patterns of [0-9]*x[0-9]* pixels' "$T/out" || fail "no screen size reported"
grep -q 'refused a request without the URL.s token (403)' "$T/err" || fail "the refusals were not reported"
grep -q "position $K: the browser's page lost the picture (page closed or reloaded); taking the position again" "$T/err" ||
    fail "position $K was not taken again after the page closed"
[ "$(grep -c '^browser page connected' "$T/out")" -ge 2 ] || fail "the reopened page was not taken"
n=$(grep -c '^frame ' "$T/s/session.txt")
[ "$n" -eq $((6 * NPOS)) ] || fail "expected $((6 * NPOS)) frames, got $n"
p=0
while [ "$p" -lt "$NPOS" ]; do
    [ "$(grep -c "^frame position=$p " "$T/s/session.txt")" -eq 6 ] || fail "position $p does not have 6 frames"
    p=$((p + 1))
done
for f in $(sed -n 's/^frame .*file=\([^ ]*\).*/\1/p' "$T/s/session.txt"); do [ -s "$T/s/$f" ] || fail "$f missing"; done
ls "$T/s" | grep -q '\.tmp' && fail "temporary file left behind"
echo "ok browser run: $n frames in $NPOS positions, position $K taken again after the page closed ($(( $(date +%s) - start )) s)"

# 3. It calibrates as the fbdev session does (the checks of tests/e2e/capture.sh).
"$BIN/eigcal-extract" "$T/s" -o "$T/lines.txt" > /dev/null || fail "eigcal-extract failed on the browser session"
nl=$(grep -c '^line ' "$T/lines.txt")
[ "$nl" -ge 60 ] || fail "only $nl lines from the browser session"
echo "lines from the browser session: $nl"
check_fake_lens "$T/s" "$T/calib.json"
echo "all browser capture checks passed in $(( $(date +%s) - start )) s"
