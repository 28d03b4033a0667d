#!/usr/bin/env bash
# The Vulkan backend on lavapipe (Mesa's software Vulkan, on this machine's
# cores) next to the CPU backend, in one run. No validation layer while
# timing. Two steps, each its own result file (machine record first):
#   axis     bench/results/lavapipe.$ISA.jsonl: fused and slices, each with
#            the exact tables (`--gpu-tables on`, the default) and with the
#            paper's per-sample pipeline (`--gpu-tables off`), on the engine
#            and the phantom at N = 1 and 5, classic and CTF, shading off
#            and on; rows tagged "run": "cpu", "fused tables on", ...
#   oblique  bench/results/lavapipe_oblique.$ISA.jsonl: the engine along
#            DIR (default 1,0.6,2), classic, N = 1 and 5, shading off and
#            on, on the CPU, fused and slices; "run": "cpu", "fused", "slices".
# FRAMES (default 2) timed Vulkan frames, 5 for the CPU; SKIP="axis" or
# "oblique" skips a step; OCRAY_ISA as in bench/lib/machine.sh. Run on a
# quiet box.
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-2}
DIR=${DIR:-1,0.6,2}
SKIP=${SKIP:-}
BIN=${CARGO_TARGET_DIR:-target}/release
skip() { [[ " $SKIP " == *" $1 "* ]]; }
DEVICE=$("$BIN/ocray" devices 2> /dev/null | head -n1 || true)

if ! skip axis; then
  common=(--workload engine,phantom -N 1,5 --correction classic,ctf --shading off,on --json --shared "$SHARED")
  J=$(results_open lavapipe command="bench/lavapipe.sh" vulkan_device="${DEVICE:-unknown}" frames_cpu=5 frames_vulkan="$FRAMES")
  "$BIN/ocray-bench" --backend cpu --frames 5 "${ISA_ARGS[@]}" "${common[@]}" 2>/dev/null | sed 's/^{/{"run": "cpu", /' >> "$J"
  for mode in fused slices; do
    for tables in on off; do
      "$BIN/ocray-bench" --backend vulkan --gpu-mode "$mode" --gpu-tables "$tables" --frames "$FRAMES" "${common[@]}" 2>/dev/null \
        | sed "s/^{/{\"run\": \"$mode tables $tables\", /" >> "$J"
    done
  done
  results_close lavapipe
fi

if ! skip oblique; then
  common=(--workload engine -N 1,5 --correction classic --shading off,on --view-dir "$DIR" --json --shared "$SHARED")
  J=$(results_open lavapipe_oblique command="bench/lavapipe.sh" vulkan_device="${DEVICE:-unknown}" view_dir="$DIR" \
    frames_cpu=5 frames_vulkan="$FRAMES")
  "$BIN/ocray-bench" --backend cpu --frames 5 "${ISA_ARGS[@]}" "${common[@]}" 2>/dev/null | sed 's/^{/{"run": "cpu", /' >> "$J"
  for mode in fused slices; do
    "$BIN/ocray-bench" --backend vulkan --gpu-mode "$mode" --frames "$FRAMES" "${common[@]}" 2>/dev/null \
      | sed "s/^{/{\"run\": \"$mode\", /" >> "$J"
  done
  results_close lavapipe_oblique
fi

results_tables lavapipe lavapipe_oblique
