#!/usr/bin/env bash
# ocray's CPU backend against VTK fixed point (shading off and on) and
# VolPack (unshaded; its harness does not shade), side by side in one run,
# on the engine, the MNI brain and the phantom at N = 1 and 5 (classic, the
# peers' correction; +z): per configuration, in this order,
#   vtk      = vtk_peer.py --mapper fixedpoint (median of FRAMES frames),
#   volpack  = VolPack's vpRenderClassifiedVolume (unshaded only),
#   one-shot = the `seconds` of `ocray render --json` in a fresh process
#              (median of ONESHOTS, default 5),
#   warm     = ocray-bench's median frame (after its untimed first frame).
# Writes bench/results/versus.$ISA.jsonl (machine record first; ratios =
# peer / ocray in docs/performance.md). Run on a quiet box.
#   WORKLOADS, NS, SHADINGS narrow the run; OCRAY_ISA as in bench/lib/machine.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-5}
ONESHOTS=${ONESHOTS:-5}
WORKLOADS=${WORKLOADS:-engine mni phantom}
NS=${NS:-1 5}
SHADINGS=${SHADINGS:-off on}
V=${OCRAY_PEERS_HOME:-$HOME/.cache/ocray-peers}
BIN=${CARGO_TARGET_DIR:-target}/release
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
"$SHARED/peers/setup.sh" > /dev/null
vol_tf() {
  case $1 in
    phantom) echo "$SHARED/data/phantom_256x256x256_uint8.raw $SHARED/conformance/tfs/phantom.json" ;;
    engine) echo "$SHARED/data/engine_256x256x128_uint8.raw $SHARED/peers/tfs/engine.json" ;;
    mni) echo "$SHARED/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz $SHARED/peers/tfs/brain.json" ;;
  esac
}
json_field() { python3 -c 'import json,sys; print(json.loads(open(sys.argv[1]).readline())[sys.argv[2]])' "$1" "$2"; }
RES=$(results_open versus command="bench/versus.sh" frames="$FRAMES" oneshots="$ONESHOTS")
for w in $WORKLOADS; do
  read -r vol tf <<<"$(vol_tf "$w")"
  for n in $NS; do
    for shad in $SHADINGS; do
      "$V/venv/bin/python" "$SHARED/peers/vtk_peer.py" "$vol" "$tf" -N "$n" --mapper fixedpoint \
        --shading "$shad" --frames "$FRAMES" --json > "$TMP/vtk.json"
      vtk=$(json_field "$TMP/vtk.json" s_per_frame)
      vp=null
      if [ "$shad" = off ]; then
        JSON=1 FRAMES=$FRAMES PEERS=volpack "$SHARED/peers/run.sh" "$vol" "$n" "$tf" > "$TMP/vp.json"
        vp=$(json_field "$TMP/vp.json" s_per_frame)
      fi
      one=() idx=()
      for _ in $(seq "$ONESHOTS"); do
        # To a file, parsed after: a reader beside the render would share
        # the cores with it.
        "$BIN/ocray" render "$vol" --tf "$tf" -N "$n" --correction classic --shading "$shad" \
          --json -o "$TMP/o.png" > "$TMP/r.json"
        one+=("$(json_field "$TMP/r.json" seconds)")
        idx+=("$(json_field "$TMP/r.json" index_seconds)")
      done
      "$BIN/ocray-bench" --workload "$w" -N "$n" --correction classic --shading "$shad" --frames "$FRAMES" \
        "${ISA_ARGS[@]}" --json --shared "$SHARED" > "$TMP/w.json" 2>/dev/null
      warm=$(json_field "$TMP/w.json" s_per_frame)
      python3 - "$w" "$n" "$shad" "$vtk" "$vp" "$warm" "$(IFS=,; echo "${idx[*]}")" "${one[@]}" >> "$RES" <<'PY'
import json, statistics, sys
w, n, shad, vtk, vp, warm, idx, *one = sys.argv[1:]
# index_s: the volume's bricks, built after the load and outside `seconds`
# (ocray's Backend::index), as VTK builds its min-max volume in an untimed
# first frame.
idx = [float(x) for x in idx.split(",") if x not in ("", "None")]
print(json.dumps({"workload": w, "N": int(n), "correction": "classic", "shading": shad,
                  "vtk_s": float(vtk), "volpack_s": None if vp == "null" else float(vp),
                  "oneshot_s": statistics.median(map(float, one)), "oneshot_all": [float(x) for x in one],
                  "index_s": statistics.median(idx) if idx else None, "warm_s": float(warm)}))
PY
      tail -1 "$RES" >&2
    done
  done
done
results_close versus
results_tables versus
