#!/usr/bin/env bash
# The viewer's speed goals (issue: `ocray view`), on the CPU backend, the
# engine along 1,0.6,2 at its default image size, with the load generator
# bench/viewer_load.rs (each client: state sent -> image received and
# decoded, one state in flight, the view turning 3 degrees a state):
#   drag1   one client dragging, N = 1 (goal: >= 20 frames/s, round trip
#           median <= 50 ms, 99th percentile <= 100 ms)
#   drag8   eight clients dragging at once (goal: each >= 3 frames/s)
#   still   full-quality PNG stills at N = 5 over the WebSocket, the same
#           view again (goal: round trip <= 1.5 x the `ocray render` frame's
#           render time plus its PNG encoding; that baseline is the fastest
#           of three `ocray render --json` processes plus the server's own
#           encode time of the same PNG)
#   load16  8 WebSocket clients dragging and 8 HTTP clients posting stills
#           at once for LOAD_SECONDS, with the server's peak resident memory
#   browser the drag in headless Chromium (bench/viewer_browser.py: mouse
#           events at 60 a second, round trips from the page's own clock;
#           needs target/pyvenv with playwright, scripts/python-tests.sh)
# Writes bench/results/viewer.$ISA.jsonl (machine record first) and
# rewrites the tables of docs/performance.md.
#
# Environment: SHARED (../shared), SECONDS_EACH (20), LOAD_SECONDS (60),
# SKIP (steps to skip: build drag1 drag8 still load16 browser).
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
SECONDS_EACH=${SECONDS_EACH:-20}
LOAD_SECONDS=${LOAD_SECONDS:-60}
SKIP=${SKIP:-}
TARGET=${CARGO_TARGET_DIR:-target}
TMP=$(mktemp -d)
skip() { [[ " $SKIP " == *" $1 "* ]]; }
log() { echo "viewer.sh: $*" >&2; }

skip build || cargo build --release --bin ocray --bin ocray-viewer-load >&2

ENGINE="$SHARED/data/engine_256x256x128_uint8.raw"
ETF="$SHARED/peers/tfs/engine.json"
TFJ=$(tr -d '\n' < "$ETF")
"$TARGET/release/ocray" view "$ENGINE" --tf "$ETF" --view-dir=1,0.6,2 > "$TMP/url" 2> "$TMP/err" &
SERVER=$!
trap 'kill $SERVER 2>/dev/null; rm -rf "$TMP"' EXIT
for _ in $(seq 50); do [ -s "$TMP/url" ] && break; sleep 0.2; done
URL=$(sed -n 's/^ocray view: //p' "$TMP/url")
[ -n "$URL" ] || { log "the server did not start: $(cat "$TMP/err")"; exit 1; }
LOAD="$TARGET/release/ocray-viewer-load"
state() { echo "{\"tf\": $TFJ, \"N\": $1, \"correction\": \"classic\"$2}"; }
# row BENCH < the load generator's line
row() { sed "s/^{/{\"bench\": \"$1\", /" >> "$J"; }

J=$(results_open viewer command="bench/viewer.sh" seconds="$SECONDS_EACH" load_seconds="$LOAD_SECONDS")
# Warm: the first frames make the tables.
"$LOAD" "$URL" --clients 1 --seconds 2 --state "$(state 1 "")" > /dev/null
skip drag1 || { log "drag1"; "$LOAD" "$URL" --clients 1 --seconds "$SECONDS_EACH" --state "$(state 1 "")" | row drag1; }
skip drag8 || { log "drag8"; "$LOAD" "$URL" --clients 8 --seconds "$SECONDS_EACH" --state "$(state 1 "")" | row drag8; }
if ! skip still; then
  log "still"
  st=$(state 5 ", \"view-dir\": [1, 0.6, 2]")
  "$LOAD" "$URL" --clients 1 --seconds "$SECONDS_EACH" --mode still --fixed --state "$st" > "$TMP/still"
  best=
  for _ in 1 2 3; do
    s=$("$TARGET/release/ocray" render "$ENGINE" --tf "$ETF" -N 5 --correction classic --view-dir=1,0.6,2 --json -o "$TMP/o.png" |
      sed -n 's/.*"seconds":\([0-9.e-]*\).*/\1/p')
    best=$(echo "$s ${best:-$s}" | awk '{print ($1 < $2) ? $1 : $2}')
  done
  sed "s/^{/{\"bench\": \"still\", \"render_seconds\": $best, /" "$TMP/still" >> "$J"
fi
if ! skip load16; then
  log "load16 ($LOAD_SECONDS s)"
  "$LOAD" "$URL" --clients 8 --seconds "$LOAD_SECONDS" --state "$(state 1 "")" > "$TMP/ws" &
  a=$!
  "$LOAD" "$URL" --clients 8 --seconds "$LOAD_SECONDS" --mode http --state "$(state 1 "")" > "$TMP/http" &
  b=$!
  wait $a $b
  hwm=$(awk '/VmHWM/ {print $2}' "/proc/$SERVER/status")
  sed "s/^{/{\"bench\": \"load16-ws\", \"server_hwm_kib\": $hwm, /" "$TMP/ws" >> "$J"
  sed "s/^{/{\"bench\": \"load16-http\", \"server_hwm_kib\": $hwm, /" "$TMP/http" >> "$J"
fi
if ! skip browser; then
  if [ -x target/pyvenv/bin/python ] && target/pyvenv/bin/python -c "import playwright" 2>/dev/null; then
    log "browser"
    target/pyvenv/bin/python bench/viewer_browser.py --seconds "$SECONDS_EACH" --ocray "$TARGET/release/ocray" \
      --shared "$SHARED" >> "$J" || log "the browser step failed"
  else
    log "browser: no target/pyvenv with playwright (run scripts/python-tests.sh once); skipped"
  fi
fi
results_close viewer
python3 bench/tables.py >&2 || log "tables.py failed"
