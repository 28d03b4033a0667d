#!/usr/bin/env bash
# The cluster's efficiency goals alone, measured so that the host's drift
# does not decide them: the engine at N = 5, static, static-interleaved and
# dynamic (8x8 and 16x16 tiles), classic and CTF, P = 1 and P = 2 (each
# rank --threads 1) alternated in REPEATS repeats, each run the median of
# FRAMES warm frames (`--repeat`); per configuration the fastest repeat.
# Efficiency = T(1) / (W T(2)), W the ranks that render at P = 2 (2; 1 for
# dynamic, whose master renders nothing).
# Writes bench/results/cluster_goal.$ISA.jsonl (machine record first) and
# rewrites the tables of docs/performance.md.
#   bench/cluster_goal.sh        REPEATS=5 FRAMES=7
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
REPEATS=${REPEATS:-5}
FRAMES=${FRAMES:-7}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cargo build --release --features mpi -q
BIN=${CARGO_TARGET_DIR:-target}/release
RES=$(results_open cluster_goal command="bench/cluster_goal.sh" repeats="$REPEATS" frames="$FRAMES")
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
for repeat in $(seq "$REPEATS"); do
  for corr in classic ctf; do
    for spec in static static-interleaved dynamic:8 dynamic:16; do
      IFS=: read -r m tile <<<"$spec"
      mode=$spec
      for p in 1 2; do
        mpirun --quiet -np "$p" "$BIN/ocray" render "$SHARED/data/engine_256x256x128_uint8.raw" \
          --tf "$SHARED/peers/tfs/engine.json" -N 5 --correction "$corr" --threads 1 --cluster "$m" \
          --tile "${tile:-16}" --repeat "$FRAMES" --json -o "$TMP/o.png" > "$TMP/r.json"
        python3 - "$repeat" "$corr" "$mode" "$p" "$TMP/r.json" >> "$RES" <<'PY'
import json, sys
rep, corr, mode, p, f = sys.argv[1:]
d = json.load(open(f))
print(json.dumps({"repeat": int(rep), "correction": corr, "mode": mode, "ranks": int(p), "seconds": d["seconds"],
                  "frames": d["repeat_seconds"], "imbalance": d["cluster"]["imbalance"]}))
PY
      done
    done
  done
done
results_close cluster_goal
results_tables cluster_goal
