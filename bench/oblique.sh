#!/usr/bin/env bash
# Oblique views (SPEC 7) side by side with VTK fixed point on the same
# direction, image size and samples per ray (../shared/peers/vtk_peer.py
# --view-dir), interleaved in repeats so both see the same box; plus the
# one-shot `ocray render` time and the accuracy of a central crop against
# the f64 reference. Writes bench/results/oblique.$ISA.jsonl (machine record
# first) and rewrites the tables of docs/performance.md.
#
# Environment:
#   SHARED   the shared/ folder (default ../shared)
#   FRAMES   timed frames per configuration (default 5)
#   REPEATS  interleaved repeats (default 3)
#   DIR      the view direction (default 1,0.6,2)
#   SKIP     space-separated steps to skip: build setup check
#   OCRAY_ISA  avx2 or avx512 (bench/lib/machine.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
. bench/lib/peers.sh
FRAMES=${FRAMES:-5}
REPEATS=${REPEATS:-3}
DIR=${DIR:-1,0.6,2}

prepare ocray ocray-bench

. bench/lib/workloads.sh

J=$(results_open oblique command="bench/oblique.sh" dir="$DIR" frames="$FRAMES" repeats="$REPEATS")
for repeat in $(seq "$REPEATS"); do
  for w in engine mni; do
    read -r VOL TF <<< "$(vol_of $w)"
    for n in 1 5; do
      for sh in off on; do
        log "repeat $repeat: $w N=$n shading $sh"
        "$V/venv/bin/python" "$SHARED/peers/vtk_peer.py" "$VOL" "$TF" -N "$n" --mapper fixedpoint \
          --view-dir "$DIR" --shading "$sh" --frames "$FRAMES" --json \
          | sed "s/^{/{\"repeat\": $repeat, \"workload\": \"$w\", \"renderer\": \"vtk-fixedpoint\", /" >> "$J" \
          || log "vtk failed ($w N=$n $sh)"
        "$TARGET/release/ocray-bench" --shared "$SHARED" --workload "$w" -N "$n" --correction classic,ctf \
          --shading "$sh" --view-dir "$DIR" --frames "$FRAMES" "${ISA_ARGS[@]}" --json \
          | sed "s/^{/{\"repeat\": $repeat, /" >> "$J"
        for c in classic ctf; do
          # One-shot: a fresh process, its reported render time.
          "$TARGET/release/ocray" render "$VOL" --tf "$TF" -N "$n" --correction "$c" --shading "$sh" \
            --view-dir "$DIR" --json -o "$TMP/o.npy" \
            | sed "s/^{/{\"repeat\": $repeat, \"workload\": \"$w\", \"renderer\": \"ocray-oneshot\", /" >> "$J"
        done
      done
    done
  done
done

if ! skip check; then
  for w in engine mni; do
    log "accuracy: $w, central 64x64 rays vs the f64 reference"
    "$TARGET/release/ocray-bench" --shared "$SHARED" --workload "$w" -N 1,5 --correction classic,ctf \
      --shading off,on --view-dir "$DIR" --frames 1 --check "${ISA_ARGS[@]}" --json \
      | sed 's/^{/{"check": true, /' >> "$J"
  done
fi
results_close oblique
results_tables oblique
