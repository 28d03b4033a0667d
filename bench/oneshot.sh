#!/usr/bin/env bash
# One image per process against warm frames and batch jobs, interleaved in
# one run: for every workload and setting,
#   one-shot = the `seconds` of `ocray render --json` in a fresh process
#              (median of ONESHOTS per repeat, default 5),
#   warm     = ocray-bench's median frame (FRAMES per repeat, default 5,
#              after its untimed first frame),
#   batch    = the median `seconds` of BATCH (default 6) identical jobs of
#              one `ocray batch` per repeat, its first job aside.
# REPEATS (default 3) repeats go over every setting in turn, and the medians
# pool the repeats, so that a noisy minute of the host weighs on every
# column alike. Writes bench/results/oneshot_BACKEND.$ISA.jsonl (machine
# record first) and rewrites the tables of docs/performance.md. Run on a
# quiet box.
#   bench/oneshot.sh                 BACKEND=vulkan for lavapipe (slow: use WORKLOADS=engine CONFIGS=... REPEATS=1)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
BACKEND=${BACKEND:-cpu}
ONESHOTS=${ONESHOTS:-5}
FRAMES=${FRAMES:-5}
BATCH=${BATCH:-6}
REPEATS=${REPEATS:-3}
WORKLOADS=${WORKLOADS:-phantom engine mni dense}
# N:correction:shading
CONFIGS=${CONFIGS:-1:classic:off 5:classic:off 1:ctf:on 5:ctf:on 5:ctf:off 5:classic:on}
BIN=${CARGO_TARGET_DIR:-target}/release
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
cat > "$TMP/dense.json" <<'JSON'
{"points": [[0.0, 0.2, 0.3, 0.8, 0.002], [0.5, 0.9, 0.9, 0.9, 0.003], [1.0, 1.0, 0.5, 0.2, 0.004]]}
JSON
. bench/lib/workloads.sh
vol_tf() {
  case $1 in
    dense) echo "$SHARED/data/phantom_256x256x256_uint8.raw $TMP/dense.json" ;;
    *) vol_of "$1" ;;
  esac
}
extra=()
if [ "$BACKEND" = vulkan ]; then extra=(vulkan_device="$("$BIN/ocray" devices 2> /dev/null | head -n1 || true)"); fi
RES=$(results_open "oneshot_$BACKEND" command="bench/oneshot.sh" backend="$BACKEND" repeats="$REPEATS" \
  oneshots="$ONESHOTS" frames="$FRAMES" batch="$BATCH" workloads="$WORKLOADS" configs="$CONFIGS" "${extra[@]}")
RAW="$TMP/raw.jsonl"
: > "$RAW"
for repeat in $(seq "$REPEATS"); do
for w in $WORKLOADS; do
  read -r vol tf <<<"$(vol_tf "$w")"
  for c in $CONFIGS; do
    IFS=: read -r n corr shad <<<"$c"
    common=(--tf "$tf" -N "$n" --correction "$corr" --shading "$shad" --backend "$BACKEND")
    one=()
    setup=()
    for _ in $(seq "$ONESHOTS"); do
      # To a file, parsed after: a reader started beside the render (a
      # python3 on the pipe) would share the cores with it.
      "$BIN/ocray" render "$vol" "${common[@]}" --json -o "$TMP/o.png" > "$TMP/r.json"
      one+=("$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["seconds"])' "$TMP/r.json")")
      setup+=("$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("setup_seconds", 0))' "$TMP/r.json")")
    done
    "$BIN/ocray-bench" --workload "$w" -N "$n" --correction "$corr" --shading "$shad" --backend "$BACKEND" --frames "$FRAMES" "${ISA_ARGS[@]}" --json --shared "$SHARED" > "$TMP/w.json" 2>/dev/null
    python3 - "$vol" "$tf" "$n" "$corr" "$shad" "$BACKEND" "$BATCH" "$TMP" <<'PY'
import json, sys
import os
vol, tf, n, corr, shad, backend, count, tmp = sys.argv[1:]
vol, tf = os.path.abspath(vol), os.path.abspath(tf)  # a manifest's paths are relative to its folder
jobs = [{"output": f"b{i}.png"} for i in range(int(count))]
json.dump({"defaults": {"volume": vol, "tf": tf, "N": int(n), "correction": corr, "shading": shad, "backend": backend},
           "jobs": jobs}, open(f"{tmp}/m.json", "w"))
PY
    "$BIN/ocray" batch "$TMP/m.json" --summary "$TMP/s.json" -q > /dev/null
    python3 - "$w" "$n" "$corr" "$shad" "$BACKEND" "$TMP/w.json" "$TMP/s.json" "${setup[*]}" "${one[@]}" >> "$RAW" <<'PY'
import json, sys
w, n, corr, shad, backend, warm, summary, setup, *one = sys.argv[1:]
secs = [j["seconds"] for j in json.load(open(summary))["jobs"]]
print(json.dumps({"workload": w, "N": int(n), "correction": corr, "shading": shad, "backend": backend,
                  "oneshot_all": [float(x) for x in one], "setup_all": [float(x) for x in setup.split()],
                  "warm_all": json.loads(open(warm).readline())["s_all"], "batch_first": secs[0], "batch_all": secs[1:] or secs}))
PY
    tail -1 "$RAW" >&2
  done
done
done
# Pooled over the repeats, in the order the settings first ran.
python3 - "$RAW" "$REPEATS" >> "$RES" <<'PY'
import json, statistics, sys
groups = {}
for line in open(sys.argv[1]):
    r = json.loads(line)
    key = (r["workload"], r["N"], r["correction"], r["shading"], r["backend"])
    g = groups.setdefault(key, {"one": [], "setup": [], "warm": [], "first": [], "batch": []})
    g["one"] += r["oneshot_all"]; g["setup"] += r["setup_all"]; g["warm"] += r["warm_all"]
    g["first"].append(r["batch_first"]); g["batch"] += r["batch_all"]
med = statistics.median
for (w, n, corr, shad, backend), g in groups.items():
    print(json.dumps({"workload": w, "N": n, "correction": corr, "shading": shad, "backend": backend, "repeats": int(sys.argv[2]),
                      "oneshot_s": med(g["one"]), "oneshot_all": g["one"], "oneshot_setup_s": med(g["setup"]),
                      "warm_s": med(g["warm"]), "warm_all": g["warm"], "batch_first_s": med(g["first"]),
                      "batch_s": med(g["batch"]), "batch_all": g["batch"]}))
PY
results_close "oneshot_$BACKEND"
results_tables "oneshot_$BACKEND"
