#!/usr/bin/env bash
# A clinical-size CT (issue: fast on the data users have): the CT head
# upsampled to 511x511x225 int16, values - 1024 (bench/clinical_volume.py,
# made under target/bench-data, never committed), a bone TF
# (bench/clinical_bone.json, s over --lo -1024 --hi 2248), shading off, +z,
# N = 1 and 5, classic and CTF, against VTK fixed point (classic) side by
# side in interleaved repeats; and the resident memory of one render
# (/usr/bin/time's maximum RSS) against the volume (112 MiB) + 10 % + 32 MiB.
# ocray: the fastest of three fresh `ocray render --json` processes a
# repeat; VTK: its render-only median. Writes bench/results/clinical.$ISA.jsonl
# and rewrites the tables of docs/performance.md.
#
# Environment: SHARED (../shared), FRAMES (VTK frames, 3), REPEATS (3),
# SKIP (build setup vtk), OCRAY_ISA (bench/lib/machine.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
. bench/lib/peers.sh
FRAMES=${FRAMES:-3}
REPEATS=${REPEATS:-3}

prepare ocray
DATA="$TARGET/bench-data"
VOL="$DATA/cthead-up_511x511x225_int16.raw"
mkdir -p "$DATA"
[ -s "$VOL" ] || "$V/venv/bin/python" bench/clinical_volume.py "$SHARED" "$VOL"
TF=bench/clinical_bone.json
NORM=(--lo=-1024 --hi=2248)

J=$(results_open clinical command="bench/clinical.sh" frames="$FRAMES" repeats="$REPEATS")
for repeat in $(seq "$REPEATS"); do
  for n in 1 5; do
    for c in classic ctf; do
      log "repeat $repeat: N=$n $c"
      for i in 1 2 3; do
        "$TARGET/release/ocray" render "$VOL" --tf "$TF" "${NORM[@]}" -N "$n" --correction "$c" --shading off --json -o "$TMP/o.npy" |
          sed "s/^{/{\"repeat\": $repeat, \"variant\": \"$c\", \"renderer\": \"ocray\", /" >> "$J"
      done
    done
    skip vtk || "$V/venv/bin/python" "$SHARED/peers/vtk_peer.py" "$VOL" "$TF" "${NORM[@]}" -N "$n" --mapper fixedpoint \
        --frames "$FRAMES" --json | sed "s/^{/{\"repeat\": $repeat, \"variant\": \"classic\", \"renderer\": \"vtk-fixedpoint\", /" >> "$J" ||
      log "vtk failed (N=$n)"
  done
done
for c in classic ctf; do
  rss=$( { /usr/bin/time -f "%M" "$TARGET/release/ocray" render "$VOL" --tf "$TF" "${NORM[@]}" -N 5 --correction "$c" \
    --shading off -o "$TMP/m.png" > /dev/null; } 2>&1 | tail -1)
  echo "{\"memory\": true, \"variant\": \"$c\", \"N\": 5, \"max_rss_kib\": $rss, \"volume_bytes\": $(stat -c %s "$VOL")}" >> "$J"
done
results_close clinical
python3 bench/tables.py >&2 || log "tables.py failed"
