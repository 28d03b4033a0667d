#!/usr/bin/env bash
# CTF against classic on the wide integer ranges users have (issue: fast on
# the data users have): the CT head (u16, ct-bone), the T2w MRI (i16,
# mri-brain) and the clinical-size CT of bench/clinical.sh (i16, a bone
# TF), +z, N = 2 and 5, shading off and on. Per configuration, classic and
# CTF in turn, REPEATS times: the median `seconds` of one `ocray batch` of
# JOBS identical jobs (its first job apart: the tables, once per process)
# and the fastest of ONESHOTS fresh `ocray render --json` processes. The
# ratio CTF / classic is taken within each repeat and its median reported
# (goal: at most 1.5). Writes bench/results/ctf.$ISA.jsonl and rewrites
# the tables of docs/performance.md.
#
# Environment: SHARED (../shared), REPEATS (3), JOBS (15), ONESHOTS (3),
# SKIP (build), OCRAY_ISA (bench/lib/machine.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
. bench/lib/peers.sh
REPEATS=${REPEATS:-3}
JOBS=${JOBS:-15}
ONESHOTS=${ONESHOTS:-3}
SKIP="${SKIP:-} setup"

prepare ocray
ROOT=$PWD
DATA="$TARGET/bench-data"
CLIN="$DATA/cthead-up_511x511x225_int16.raw"
[ -s "$CLIN" ] || { mkdir -p "$DATA"; "$V/venv/bin/python" bench/clinical_volume.py "$SHARED" "$CLIN"; }
SHARED_ABS=$(cd "$SHARED" && pwd)
# name | volume | TF key and value | extra keys (JSON)
WORK=(
  "cthead|$SHARED_ABS/data/cthead_256x256x113_uint16.raw|tf-preset|ct-bone|{}"
  "t2w|$SHARED_ABS/data/T2w.nii.gz|tf-preset|mri-brain|{}"
  "clinical|$(cd "$(dirname "$CLIN")" && pwd)/$(basename "$CLIN")|tf|$ROOT/bench/clinical_bone.json|{\"lo\": -1024, \"hi\": 2248}"
)
J=$(results_open ctf command="bench/ctf.sh" repeats="$REPEATS" jobs="$JOBS" oneshots="$ONESHOTS")
for repeat in $(seq "$REPEATS"); do
  for w in "${WORK[@]}"; do
    IFS='|' read -r name vol tfkey tf extra <<<"$w"
    for n in 2 5; do
      for shad in off on; do
        for c in classic ctf; do
          log "repeat $repeat: $name N=$n shading $shad $c"
          python3 - "$vol" "$tfkey" "$tf" "$extra" "$n" "$c" "$shad" "$JOBS" "$TMP" > "$TMP/m.json" <<'PY'
import json, sys
vol, tfkey, tf, extra, n, c, shad, jobs, tmp = sys.argv[1:]
job = {"volume": vol, tfkey: tf, "N": int(n), "correction": c, "shading": shad, **json.loads(extra)}
print(json.dumps({"jobs": [dict(job, output=f"{tmp}/b{i}.npy") for i in range(int(jobs))]}))
PY
          "$TARGET/release/ocray" batch "$TMP/m.json" --summary "$TMP/s.json" > /dev/null
          args=(--"$tfkey" "$tf")
          [ "$name" = clinical ] && args+=(--lo=-1024 --hi=2248)
          one=()
          for _ in $(seq "$ONESHOTS"); do
            "$TARGET/release/ocray" render "$vol" "${args[@]}" -N "$n" --correction "$c" --shading "$shad" \
              --json -o "$TMP/o.npy" > "$TMP/r.json"
            one+=("$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["seconds"])' "$TMP/r.json")")
          done
          python3 - "$TMP/s.json" "$repeat" "$name" "$n" "$c" "$shad" "${one[@]}" >> "$J" <<'PY'
import json, statistics, sys
summary, repeat, name, n, c, shad, *one = sys.argv[1:]
s = json.load(open(summary))
jobs = s["jobs"] if isinstance(s, dict) else s
secs = [j["seconds"] for j in jobs[1:] if j.get("seconds") is not None]
print(json.dumps({"repeat": int(repeat), "workload": name, "N": int(n), "correction": c, "shading": shad,
                  "batch_s": statistics.median(secs), "oneshot_s": min(map(float, one))}))
PY
        done
      done
    done
  done
done
results_close ctf
python3 bench/tables.py >&2 || log "tables.py failed"
