#!/usr/bin/env bash
# Cluster speed-up (feature mpi): T(1 rank) / T(P ranks), every rank
# --threads 1, for static, static-interleaved, dynamic (8x8 and 16x16
# tiles; its workers are P - 1) and slabs, classic and CTF, N = 5, three
# volumes, +z.
# T is rank 0's render time of the frame (communication included), the
# median of FRAMES warm frames of one mpirun (`--repeat`). Ranks beyond the cores are oversubscribed (and
# marked so). Writes bench/results/cluster.$ISA.jsonl (machine record
# first) and the speed-up plot cluster.$ISA.png, and rewrites the tables of
# docs/performance.md. The plot needs matplotlib: a venv in
# ${XDG_CACHE_HOME:-~/.cache}/ocray-paper, made once (PyPI).
#   bench/cluster.sh          RANKS="1 2 3 4" FRAMES=7
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
RANKS=${RANKS:-1 2 3 4}
FRAMES=${FRAMES:-7}
CORES=$(nproc)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cargo build --release --features mpi -q
BIN=${CARGO_TARGET_DIR:-target}/release
RES=$(results_open cluster command="bench/cluster.sh" ranks="$RANKS" frames="$FRAMES")
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
VOLS=("engine $SHARED/data/engine_256x256x128_uint8.raw --tf $SHARED/peers/tfs/engine.json"
      "mni $SHARED/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz --tf $SHARED/peers/tfs/brain.json"
      "head $SHARED/data/cthead_256x256x113_uint16.raw --spacing 1 1 2 --tf-preset ct-bone")
for v in "${VOLS[@]}"; do
  read -r name rest <<<"$v"
  read -ra vargs <<<"$rest"
  for corr in classic ctf; do
    for mode in static static-interleaved dynamic:8 dynamic:16 slabs; do
      IFS=: read -r m tile <<<"$mode"
      for p in $RANKS; do
        # One mpirun, FRAMES warm frames (the ranks keep their backends);
        # its median, as the paper times frames of a running renderer, not
        # process starts (which on this VM vary by ±40 %).
        mpirun --quiet --oversubscribe -np "$p" "$BIN/ocray" render "${vargs[@]}" -N 5 --correction "$corr" \
          --threads 1 --cluster "$m" --tile "${tile:-16}" --repeat "$FRAMES" --json -o "$TMP/o.png" > "$TMP/r.json"
        mapfile -t times < <(python3 -c 'import json,sys; print(*json.load(open(sys.argv[1]))["repeat_seconds"], sep="\n")' "$TMP/r.json")
        python3 - "$name" "$corr" "$mode" "$p" "$CORES" "$TMP/r.json" "${times[@]}" >> "$RES" <<'PY'
import json, statistics, sys
name, corr, mode, p, cores, last, *t = sys.argv[1:]
c = json.load(open(last))["cluster"]
print(json.dumps({"volume": name, "correction": corr, "mode": mode, "ranks": int(p),
                  "oversubscribed": int(p) > int(cores), "seconds": statistics.median(map(float, t)),
                  "all": [float(x) for x in t], "imbalance": c["imbalance"],
                  "bytes": sum(r["bytes_sent"] for r in c["per_rank"])}))
PY
        tail -1 "$RES" >&2
      done
    done
  done
done
results_close cluster
VENV=${XDG_CACHE_HOME:-$HOME/.cache}/ocray-paper
if [ ! -x "$VENV/bin/python" ]; then python3 -m venv "$VENV"; "$VENV/bin/pip" install -q -r bench/paper/requirements.txt; fi
"$VENV/bin/python" - "$(results_file cluster)" "$BENCH_RESULTS/cluster.$ISA.png" <<'PY'
import json, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
rows = [r for r in map(json.loads, open(sys.argv[1])) if "machine" not in r]
base = {(r["volume"], r["correction"], r["mode"]): r["seconds"] for r in rows if r["ranks"] == 1}
for r in rows:
    r["speedup"] = base[(r["volume"], r["correction"], r["mode"])] / r["seconds"]
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
top = max(r["ranks"] for r in rows)
for ax, corr in zip(axes, ["classic", "ctf"]):
    for key in sorted({(r["volume"], r["mode"]) for r in rows}):
        pts = [(r["ranks"], r["speedup"]) for r in rows if (r["volume"], r["mode"]) == key and r["correction"] == corr]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=3, label=f"{key[0]} {key[1]}")
    ax.plot([1, top], [1, top], color="grey", ls="--", lw=1)
    ax.set_title(f"speed-up, {corr}, N = 5 (ranks > cores oversubscribed)")
    ax.set_xlabel("ranks")
    ax.legend(fontsize=6)
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=100)
PY
results_tables cluster
