#!/usr/bin/env bash
# Oblique views (SPEC 7) side by side with VTK fixed point on the same
# direction, image size and samples per ray (../shared/peers/vtk_peer.py
# --view-dir), interleaved in rounds so both see the same box; plus the
# one-shot `ocray render` time and the accuracy of a central crop against
# the f64 reference. Writes bench/results/oblique.jsonl and oblique.md.
#
# Environment:
#   SHARED   the shared/ folder (default ../shared)
#   FRAMES   timed frames per configuration (default 5)
#   ROUNDS   interleaved rounds (default 3)
#   DIR      the view direction (default 1,0.6,2)
#   SKIP     space-separated steps to skip: build setup check
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-5}
ROUNDS=${ROUNDS:-3}
DIR=${DIR:-1,0.6,2}
SKIP=${SKIP:-}
OUT=bench/results
TARGET=${CARGO_TARGET_DIR:-target}
V=${OCRAY_PEERS_HOME:-$HOME/.cache/ocray-peers}
mkdir -p "$OUT"
skip() { [[ " $SKIP " == *" $1 "* ]]; }
log() { echo "oblique.sh: $*" >&2; }

skip build || cargo build --release --bin ocray --bin ocray-bench >&2
skip setup || "$SHARED/peers/setup.sh" >&2

vol_of() {
  case $1 in
    engine) echo "$SHARED/data/engine_256x256x128_uint8.raw $SHARED/peers/tfs/engine.json" ;;
    mni) echo "$SHARED/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz $SHARED/peers/tfs/brain.json" ;;
  esac
}

J=$OUT/oblique.jsonl
: > "$J"
echo "{\"machine\": \"$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), nproc $(nproc)\", \"git\": \"$(git rev-parse --short HEAD)\", \"loadavg\": \"$(cut -d' ' -f1-3 /proc/loadavg)\", \"dir\": \"$DIR\"}" >> "$J"
for round in $(seq "$ROUNDS"); do
  for w in engine mni; do
    read -r VOL TF <<< "$(vol_of $w)"
    for n in 1 5; do
      for sh in off on; do
        log "round $round: $w N=$n shading $sh"
        "$V/venv/bin/python" "$SHARED/peers/vtk_peer.py" "$VOL" "$TF" -N "$n" --mapper fixedpoint \
          --view-dir "$DIR" --shading "$sh" --frames "$FRAMES" --json \
          | sed "s/^{/{\"round\": $round, \"workload\": \"$w\", \"renderer\": \"vtk-fixedpoint\", /" >> "$J" \
          || log "vtk failed ($w N=$n $sh)"
        "$TARGET/release/ocray-bench" --shared "$SHARED" --workload "$w" -N "$n" --correction classic,ctf \
          --shading "$sh" --view-dir "$DIR" --frames "$FRAMES" --json \
          | sed "s/^{/{\"round\": $round, /" >> "$J"
        for c in classic ctf; do
          # One-shot: a fresh process, its reported render time.
          "$TARGET/release/ocray" render "$VOL" --tf "$TF" -N "$n" --correction "$c" --shading "$sh" \
            --view-dir "$DIR" --json -o /tmp/ocray-oblique-bench.npy \
            | sed "s/^{/{\"round\": $round, \"workload\": \"$w\", \"renderer\": \"ocray-oneshot\", /" >> "$J"
        done
      done
    done
  done
done

if ! skip check; then
  for w in engine mni; do
    log "accuracy: $w, central 64x64 rays vs the f64 reference"
    "$TARGET/release/ocray-bench" --shared "$SHARED" --workload "$w" -N 1,5 --correction classic,ctf \
      --shading off,on --view-dir "$DIR" --frames 1 --check --json \
      | sed 's/^{/{"check": true, /' >> "$J"
  done
fi

python3 bench/oblique_summary.py "$J" > "$OUT/oblique.md"
log "wrote $OUT/oblique.jsonl and $OUT/oblique.md"
