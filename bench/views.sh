#!/usr/bin/env bash
# SPEC 10-12 views side by side with VTK fixed point (interleaved repeats):
# MIP along +z (engine, MNI; N = 1 and 5) against VTK's MIP
# (vtk_peer.py --blend mip); the perspective frame of the engine along
# 1,0.6,2 (fov 30, N = 5, classic, shading off / on) against the
# orthographic frame of the same direction and size and against VTK in
# perspective (vtk_peer.py --perspective 30); the engine along +z at N = 5
# through the crop 0,127.3,0,255,0,127 against the uncropped frame.
# ocray: one-shot `ocray render --json` seconds in a fresh process; VTK:
# its render-only median. Writes bench/results/views.$ISA.jsonl (machine
# record first) and rewrites the tables of docs/performance.md.
#
# Environment: SHARED (../shared), FRAMES (VTK frames, 5), REPEATS (3),
# SKIP (steps to skip: build setup), OCRAY_ISA (bench/lib/machine.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
. bench/lib/peers.sh
FRAMES=${FRAMES:-5}
REPEATS=${REPEATS:-3}

prepare ocray

ENGINE="$SHARED/data/engine_256x256x128_uint8.raw"
ETF="$SHARED/peers/tfs/engine.json"
MNI="$SHARED/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz"
MTF="$SHARED/peers/tfs/brain.json"

# ocray BENCH WORKLOAD VARIANT VOLUME TF ARGS...: one fresh process.
ocray() {
  local bench=$1 w=$2 variant=$3 vol=$4 tf=$5
  shift 5
  "$TARGET/release/ocray" render "$vol" --tf "$tf" "$@" --json -o "$TMP/o.npy" |
    sed "s/^{/{\"repeat\": $repeat, \"bench\": \"$bench\", \"workload\": \"$w\", \"variant\": \"$variant\", \"renderer\": \"ocray\", /" >> "$J"
}
# vtk BENCH WORKLOAD VARIANT VOLUME TF ARGS...: VTK fixed point.
vtk() {
  local bench=$1 w=$2 variant=$3 vol=$4 tf=$5
  shift 5
  "$V/venv/bin/python" "$SHARED/peers/vtk_peer.py" "$vol" "$tf" --mapper fixedpoint --frames "$FRAMES" "$@" --json |
    sed "s/^{/{\"repeat\": $repeat, \"bench\": \"$bench\", \"workload\": \"$w\", \"variant\": \"$variant\", \"renderer\": \"vtk-fixedpoint\", /" >> "$J" ||
    log "vtk failed ($bench $w $variant $*)"
}

J=$(results_open views command="bench/views.sh" frames="$FRAMES" repeats="$REPEATS")
for repeat in $(seq "$REPEATS"); do
  for n in 1 5; do
    log "repeat $repeat: mip N=$n"
    for i in 1 2 3; do ocray mip engine "N$n" "$ENGINE" "$ETF" -N "$n" --blend mip; done
    vtk mip engine "N$n" "$ENGINE" "$ETF" -N "$n" --blend mip
    for i in 1 2 3; do ocray mip mni "N$n" "$MNI" "$MTF" -N "$n" --blend mip; done
    vtk mip mni "N$n" "$MNI" "$MTF" -N "$n" --blend mip
  done
  for sh in off on; do
    log "repeat $repeat: perspective, shading $sh"
    for i in 1 2 3; do
      ocray persp engine "perspective-$sh" "$ENGINE" "$ETF" -N 5 --correction classic --shading "$sh" \
        --projection perspective --view-dir 1,0.6,2
      ocray persp engine "orthographic-$sh" "$ENGINE" "$ETF" -N 5 --correction classic --shading "$sh" \
        --view-dir 1,0.6,2 --size 285,306
    done
    vtk persp engine "perspective-$sh" "$ENGINE" "$ETF" -N 5 --shading "$sh" --perspective 30 --view-dir 1,0.6,2
  done
  log "repeat $repeat: crop"
  for c in classic ctf; do
    for i in 1 2 3; do
      ocray crop engine "cropped-$c" "$ENGINE" "$ETF" -N 5 --correction "$c" --crop 0,127.3,0,255,0,127
      ocray crop engine "whole-$c" "$ENGINE" "$ETF" -N 5 --correction "$c"
    done
  done
done
results_close views
results_tables views
