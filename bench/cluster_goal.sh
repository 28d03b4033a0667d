#!/usr/bin/env bash
# Issue 8's efficiency goals alone, measured so that the host's drift does
# not decide them: the engine at N = 5, static, static-interleaved and
# dynamic (8x8 and 16x16 tiles), classic and CTF, P = 1 and P = 2 (each
# rank --threads 1) alternated in ROUNDS rounds, each run the median of
# FRAMES warm frames (`--repeat`); per configuration the fastest round.
# Efficiency = T(1) / (W T(2)), W the ranks that render at P = 2 (2; 1 for
# dynamic, whose master renders nothing).
# Writes bench/results/cluster_goal.{jsonl,md}.
#   bench/cluster_goal.sh        ROUNDS=5 FRAMES=7
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED=${SHARED:-../shared}
ROUNDS=${ROUNDS:-5}
FRAMES=${FRAMES:-7}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cargo build --release --features mpi -q
OUT=bench/results
RES=$OUT/cluster_goal.jsonl
: > "$RES"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
for round in $(seq "$ROUNDS"); do
  for corr in classic ctf; do
    for spec in static static-interleaved dynamic:8 dynamic:16; do
      IFS=: read -r m tile <<<"$spec"
      mode=$spec
      for p in 1 2; do
        mpirun --quiet -np "$p" target/release/ocray render "$SHARED/data/engine_256x256x128_uint8.raw" \
          --tf "$SHARED/peers/tfs/engine.json" -N 5 --correction "$corr" --threads 1 --cluster "$m" \
          --tile "${tile:-16}" --repeat "$FRAMES" --json -o "$TMP/o.png" > "$TMP/r.json"
        python3 - "$round" "$corr" "$mode" "$p" "$TMP/r.json" >> "$RES" <<'PY'
import json, sys
rnd, corr, mode, p, f = sys.argv[1:]
d = json.load(open(f))
print(json.dumps({"round": int(rnd), "correction": corr, "mode": mode, "ranks": int(p), "seconds": d["seconds"],
                  "frames": d["repeat_seconds"], "imbalance": d["cluster"]["imbalance"]}))
PY
      done
    done
  done
done
python3 - "$RES" > "$OUT/cluster_goal.md" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
print(f"Engine, N = 5, shading on (the render default), +z; each rank --threads 1; {max(r['round'] for r in rows)} rounds, fastest round's median frame.\n")
print("| correction | mode | T(1) s | T(2) s | speed-up | efficiency | median round's efficiency | imbalance at P = 2 | T(2) over the rounds |")
print("|---|---|---:|---:|---:|---:|---:|---:|---|")
for corr in ["classic", "ctf"]:
    for mode in ["static", "static-interleaved", "dynamic:8", "dynamic:16"]:
        w = 1 if mode.startswith("dynamic") else 2
        sel = lambda p: [r for r in rows if r["correction"] == corr and r["mode"] == mode and r["ranks"] == p]
        t1 = min(r["seconds"] for r in sel(1))
        best2 = min(sel(2), key=lambda r: r["seconds"])
        sp = t1 / best2["seconds"]
        spread = ", ".join(f"{r['seconds']:.4f}" for r in sel(2))
        med = statistics.median(r["seconds"] for r in sel(1)) / statistics.median(r["seconds"] for r in sel(2)) / w
        print(f"| {corr} | {mode} | {t1:.4f} | {best2['seconds']:.4f} | {sp:.2f} | {100 * sp / w:.0f} % | {100 * med:.0f} % | {best2['imbalance']:.2f} | {spread} |")
PY
cat "$OUT/cluster_goal.md"
