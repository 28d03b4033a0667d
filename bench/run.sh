#!/usr/bin/env bash
# The axis-view benchmark: build, ocray on every workload/N/correction/
# shading, the peers (VTK, VolPack) on the same work, interleaved repeats of
# the key comparison, peak memory per workload and the accuracy check.
# Each step writes bench/results/NAME.$ISA.jsonl (NAME: axis, peers, key,
# memory, check; ISA from bench/lib/machine.sh), its first line the machine
# record, and replaces that file only when the step ends; a skipped step
# leaves its file alone. Then the tables of docs/performance.md are
# rewritten (bench/tables.py).
#
# Environment:
#   SHARED      the shared/ folder (default ../shared, from the repo root)
#   FRAMES      timed frames per configuration (default 5)
#   REPEATS     interleaved repeats of the key comparison (default 3)
#   PEERS       peers of the full peer run (default: all four)
#   KEY_PEERS   peers of the key comparison (default: vtk-fixedpoint volpack)
#   SKIP        space-separated steps to skip: build setup cpu peers key mem check
#   OCRAY_ISA   avx2 or avx512 (default: what the CPU has; avx2 on an
#               AVX-512 CPU times the baseline copy, ocray-bench --isa baseline)
#   CARGO_TARGET_DIR  as for cargo (default target/)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-5}
REPEATS=${REPEATS:-3}
PEERS=${PEERS:-vtk-fixedpoint vtk-gpu volpack volpack-raw}
KEY_PEERS=${KEY_PEERS:-vtk-fixedpoint volpack}
SKIP=${SKIP:-}
TARGET=${CARGO_TARGET_DIR:-target}
BIN=$TARGET/release/ocray-bench
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

skip() { [[ " $SKIP " == *" $1 "* ]]; }
log() { echo "run.sh: $*" >&2; }

. bench/lib/workloads.sh

if ! skip build; then
  log "building release"
  cargo build --release --bin ocray-bench >&2
fi
if ! skip setup; then
  log "peers setup"
  "$SHARED/peers/setup.sh" >&2
fi

# 1. ocray, every configuration (results/axis).
if ! skip cpu; then
  log "ocray: all workloads, N 1,2,5, four corrections, shading off/on ($ISA)"
  J=$(results_open axis command="bench/run.sh (step cpu)" frames="$FRAMES")
  "$BIN" --shared "$SHARED" --workload all --frames "$FRAMES" "${ISA_ARGS[@]}" --json >> "$J"
  results_close axis
fi

# 2. The peers, same work (classic, shading off, +z) at N = 1, 2, 5 (results/peers).
if ! skip peers; then
  J=$(results_open peers command="bench/run.sh (step peers)" frames="$FRAMES")
  for w in engine mni phantom; do
    for n in 1 2 5; do
      log "peers: $w N=$n ($PEERS)"
      # shellcheck disable=SC2046
      JSON=1 FRAMES=$FRAMES PEERS="$PEERS" "$SHARED/peers/run.sh" $(vol_of $w | cut -d' ' -f1) "$n" $(vol_of $w | cut -d' ' -f2) \
        | sed "s/^{/{\"workload\": \"$w\", /" >> "$J" || log "a peer failed ($w N=$n), see $J"
    done
  done
  results_close peers
fi

# 3. The key comparison, interleaved: ocray then the peers, REPEATS repeats (results/key).
if ! skip key; then
  J=$(results_open key command="bench/run.sh (step key)" frames="$FRAMES" repeats="$REPEATS")
  for r in $(seq 1 "$REPEATS"); do
    for w in engine mni phantom; do
      log "key repeat $r: $w N=5 classic shading off"
      "$BIN" --shared "$SHARED" --workload $w -N 5 --correction classic --shading off --frames "$FRAMES" "${ISA_ARGS[@]}" --json \
        | sed "s/^{/{\"repeat\": $r, /" >> "$J"
      # shellcheck disable=SC2046
      JSON=1 FRAMES=$FRAMES PEERS="$KEY_PEERS" "$SHARED/peers/run.sh" $(vol_of $w | cut -d' ' -f1) 5 $(vol_of $w | cut -d' ' -f2) \
        | sed "s/^{/{\"repeat\": $r, \"workload\": \"$w\", /" >> "$J" || log "a peer failed ($w)"
    done
  done
  results_close key
fi

# 4. Peak memory: one fresh process per workload (all its configurations),
#    VmHWM from the process itself and /usr/bin/time -v's figures beside it
#    (results/memory).
if ! skip mem; then
  J=$(results_open memory command="bench/run.sh (step mem)")
  for w in phantom engine mni dense; do
    log "peak memory: $w"
    /usr/bin/time -v "$BIN" --shared "$SHARED" --workload $w --frames 1 --peak-mem "${ISA_ARGS[@]}" --json \
      > "$TMP/mem.out" 2> "$TMP/mem.time"
    python3 - "$TMP/mem.out" "$TMP/mem.time" >> "$J" <<'PY'
import json, re, sys
row = next(json.loads(l) for l in open(sys.argv[1]) if '"peak-mem"' in l)
t = open(sys.argv[2]).read()
def field(pattern):
    m = re.search(pattern, t)
    return m.group(1) if m else None
rss = field(r"Maximum resident set size \(kbytes\): (\d+)")
cpu = field(r"Percent of CPU this job got: (\d+)%")
row["time_max_rss_kib"] = int(rss) if rss else None
row["time_elapsed"] = field(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)")
row["time_cpu_pct"] = int(cpu) if cpu else None
print(json.dumps(row))
PY
  done
  results_close memory
fi

# 5. Accuracy against the f64 reference on the central 64x64 rays, early ray
#    termination on, then off (strict 1e-5 / 2e-5) (results/check).
if ! skip check; then
  J=$(results_open check command="bench/run.sh (step check)" crop=64)
  log "accuracy check (f64 reference on the central 64x64 rays)"
  "$BIN" --shared "$SHARED" --workload all --frames 1 --check --crop 64 "${ISA_ARGS[@]}" --json >> "$J"
  log "accuracy check with early ray termination off"
  "$BIN" --shared "$SHARED" --workload all --frames 1 --check --crop 64 --ert off "${ISA_ARGS[@]}" --json >> "$J"
  results_close check
fi

results_tables axis peers key memory check
