#!/usr/bin/env bash
# The Vulkan backend on lavapipe against VTK's GPU ray caster
# (vtkOpenGLGPUVolumeRayCastMapper, `vtk_peer.py --mapper gpu`) on
# llvmpipe: the same LLVM software driver on the same cores, so the fair
# software-driver comparison. The engine and the MNI template, N = 5,
# classic, +z, shading off and on; ocray fused and slices with the exact
# tables (`ocray-bench --backend vulkan`, its median frame), VTK its
# render-only median; interleaved in repeats so both see the same box.
# Writes bench/results/lavapipe_vtk.$ISA.jsonl (machine record first) and
# rewrites the table of docs/performance.md. Run on a quiet box.
#
# Environment:
#   SHARED   the shared/ folder (default ../shared)
#   FRAMES   timed frames per configuration (default 3)
#   REPEATS  interleaved repeats (default 3)
#   SKIP     space-separated steps to skip: build setup
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
. bench/lib/peers.sh
FRAMES=${FRAMES:-3}
REPEATS=${REPEATS:-3}

prepare ocray ocray-bench
DEVICE=$("$TARGET/release/ocray" devices 2> /dev/null | head -n1 || true)

. bench/lib/workloads.sh

J=$(results_open lavapipe_vtk command="bench/lavapipe_vtk.sh" vulkan_device="${DEVICE:-unknown}" frames="$FRAMES" \
  repeats="$REPEATS")
for repeat in $(seq "$REPEATS"); do
  for w in engine mni; do
    read -r VOL TF <<< "$(vol_of $w)"
    for sh in off on; do
      log "repeat $repeat: $w N=5 shading $sh"
      "$V/venv/bin/python" "$SHARED/peers/vtk_peer.py" "$VOL" "$TF" -N 5 --mapper gpu --shading "$sh" \
        --frames "$FRAMES" --json \
        | sed "s/^{/{\"repeat\": $repeat, \"workload\": \"$w\", \"renderer\": \"vtk-gpu\", /" >> "$J" \
        || log "vtk failed ($w $sh)"
      for mode in fused slices; do
        "$TARGET/release/ocray-bench" --shared "$SHARED" --workload "$w" -N 5 --correction classic \
          --shading "$sh" --backend vulkan --gpu-mode "$mode" --frames "$FRAMES" --json \
          | sed "s/^{/{\"repeat\": $repeat, \"run\": \"$mode\", /" >> "$J"
      done
    done
  done
done
results_close lavapipe_vtk
results_tables lavapipe_vtk
