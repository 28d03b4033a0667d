#!/usr/bin/env bash
# The whole benchmark: build, ocray on every workload/N/correction/shading,
# the peers (VTK, VolPack) on the same work, interleaved repeats of the key
# comparison, peak memory per workload, the accuracy check, and a markdown
# summary in bench/results/summary.md. Idempotent: every output file is
# rewritten; nothing outside bench/results/ (and the build folder and the
# peers' cache) is written.
#
# Environment:
#   SHARED      the shared/ folder (default ../shared, from the repo root)
#   FRAMES      timed frames per configuration (default 5)
#   REPEATS     interleaved rounds of the key comparison (default 3)
#   PEERS       peers of the full peer run (default: all four)
#   KEY_PEERS   peers of the interleaved rounds (default: vtk-fixedpoint volpack)
#   SKIP        space-separated steps to skip: build setup cpu peers key mem check
#   CARGO_TARGET_DIR  as for cargo (default target/)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-5}
REPEATS=${REPEATS:-3}
PEERS=${PEERS:-vtk-fixedpoint vtk-gpu volpack volpack-raw}
KEY_PEERS=${KEY_PEERS:-vtk-fixedpoint volpack}
SKIP=${SKIP:-}
OUT=bench/results
TARGET=${CARGO_TARGET_DIR:-target}
BIN=$TARGET/release/ocray-bench
mkdir -p "$OUT"

skip() { [[ " $SKIP " == *" $1 "* ]]; }
log() { echo "run.sh: $*" >&2; }

vol_of() {
  case $1 in
    phantom) echo "$SHARED/data/phantom_256x256x256_uint8.raw $SHARED/conformance/tfs/phantom.json" ;;
    engine) echo "$SHARED/data/engine_256x256x128_uint8.raw $SHARED/peers/tfs/engine.json" ;;
    mni) echo "$SHARED/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz $SHARED/peers/tfs/brain.json" ;;
  esac
}

if ! skip build; then
  log "building release"
  cargo build --release --bin ocray-bench >&2
fi
if ! skip setup; then
  log "peers setup"
  "$SHARED/peers/setup.sh" >&2
fi

{
  echo "date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
  echo "host: $(uname -srm)"
  echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), nproc $(nproc)"
  echo "flags: $(grep -m1 '^flags' /proc/cpuinfo | tr ' ' '\n' | grep -E '^(avx2|avx512f|fma)$' | tr '\n' ' ')"
  echo "mem: $(grep MemTotal /proc/meminfo | awk '{print $2/1048576 " GiB"}')"
  echo "git: $(git rev-parse --short HEAD 2>/dev/null || echo '?')$(git diff --quiet 2>/dev/null || echo ' (dirty)')"
  echo "rustc: $(rustc --version)"
  echo "loadavg at start: $(cut -d' ' -f1-3 /proc/loadavg)"
} > "$OUT/machine.txt"

# 1. ocray, every configuration.
if ! skip cpu; then
  log "ocray: all workloads, N 1,2,5, four corrections, shading off/on"
  "$BIN" --shared "$SHARED" --workload all --frames "$FRAMES" --json > "$OUT/cpu.jsonl"
fi

# 2. The peers, same work (classic, shading off, +z) at N = 1, 2, 5.
if ! skip peers; then
  : > "$OUT/peers.jsonl"
  for w in engine mni phantom; do
    for n in 1 2 5; do
      log "peers: $w N=$n ($PEERS)"
      # shellcheck disable=SC2046
      JSON=1 FRAMES=$FRAMES PEERS="$PEERS" "$SHARED/peers/run.sh" $(vol_of $w | cut -d' ' -f1) "$n" $(vol_of $w | cut -d' ' -f2) \
        | sed "s/^{/{\"workload\": \"$w\", /" >> "$OUT/peers.jsonl" || log "a peer failed ($w N=$n), see peers.jsonl"
    done
  done
fi

# 3. The key comparison, interleaved: ocray then the peers, REPEATS rounds.
if ! skip key; then
  : > "$OUT/key.jsonl"
  for r in $(seq 1 "$REPEATS"); do
    for w in engine mni phantom; do
      log "key round $r: $w N=5 classic shading off"
      "$BIN" --shared "$SHARED" --workload $w -N 5 --correction classic --shading off --frames "$FRAMES" --json \
        | sed "s/^{/{\"round\": $r, /" >> "$OUT/key.jsonl"
      # shellcheck disable=SC2046
      JSON=1 FRAMES=$FRAMES PEERS="$KEY_PEERS" "$SHARED/peers/run.sh" $(vol_of $w | cut -d' ' -f1) 5 $(vol_of $w | cut -d' ' -f2) \
        | sed "s/^{/{\"round\": $r, \"workload\": \"$w\", /" >> "$OUT/key.jsonl" || log "a peer failed ($w)"
    done
  done
fi

# 4. Peak memory: one fresh process per workload (all its configurations),
#    VmHWM from the process itself and /usr/bin/time -v's maximum RSS.
if ! skip mem; then
  : > "$OUT/memory.jsonl"
  : > "$OUT/memory.txt"
  for w in phantom engine mni dense; do
    log "peak memory: $w"
    /usr/bin/time -v "$BIN" --shared "$SHARED" --workload $w --frames 1 --peak-mem --json \
      > "$OUT/.mem_$w.out" 2> "$OUT/.mem_$w.time"
    grep '"peak-mem"' "$OUT/.mem_$w.out" >> "$OUT/memory.jsonl"
    {
      echo "== $w: ocray-bench --workload $w --frames 1 --peak-mem (all 24 configurations)"
      grep '"peak-mem"' "$OUT/.mem_$w.out"
      grep -E 'Maximum resident set size|Elapsed \(wall clock\)|Percent of CPU' "$OUT/.mem_$w.time"
    } >> "$OUT/memory.txt"
    rm -f "$OUT/.mem_$w.out" "$OUT/.mem_$w.time"
  done
fi

# 5. Accuracy against the f64 reference on the central 64x64 rays.
if ! skip check; then
  log "accuracy check (f64 reference on the central 64x64 rays)"
  "$BIN" --shared "$SHARED" --workload all --frames 1 --check --crop 64 --json > "$OUT/check.jsonl"
  log "accuracy check with early ray termination off (strict 1e-5 / 2e-5)"
  "$BIN" --shared "$SHARED" --workload all --frames 1 --check --crop 64 --ert off --json > "$OUT/check_ert_off.jsonl"
fi

echo "loadavg at end: $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT/machine.txt"

python3 - "$OUT" > "$OUT/summary.md" <<'EOF'
import json, os, statistics, sys
out = sys.argv[1]
def rows(name):
    p = os.path.join(out, name)
    if not os.path.exists(p):
        return []
    return [json.loads(l) for l in open(p) if l.strip()]
cpu, peers, key, mem = rows("cpu.jsonl"), rows("peers.jsonl"), rows("key.jsonl"), rows("memory.jsonl")
chk, chk_off = rows("check.jsonl"), rows("check_ert_off.jsonl")
print("# ocray benchmark results\n")
print("```\n" + open(os.path.join(out, "machine.txt")).read().strip() + "\n```\n")

if cpu:
    print("## ocray CPU, every configuration (+z view, ERT on, skipping on)\n")
    print("| workload | N | correction | shading | s/frame (median) | min | samples/s (median) | cells skipped |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in cpu:
        print(f"| {r['workload']} | {r['N']} | {r['correction']} | {r['shading']} | {r['s_per_frame']:.4f} | {r['s_min']:.4f} | {r['samples_per_s']:.3e} | {r['skipped_pct']:.1f} % |")
    print()

def ocray_at(w, n):
    for r in cpu:
        if r["workload"] == w and r["N"] == n and r["correction"] == "classic" and r["shading"] == "off":
            return r
def peer_at(w, n, name):
    for r in peers:
        if r.get("workload") == w and r["N"] == n and r["peer"] == name:
            return r if r.get("ok") else None

if peers:
    names = []
    for r in peers:
        if r["peer"] not in names:
            names.append(r["peer"])
    print("## ocray vs the peers, same run (classic, shading off, +z; one run each, FRAMES medians)\n")
    print("Ratio = peer s/frame ÷ ocray s/frame (> 1: ocray faster).\n")
    print("| workload | N | ocray s/frame | " + " | ".join(f"{n} s/frame | ratio" for n in names) + " |")
    print("| --- | --- | --- | " + " | ".join("--- | ---" for _ in names) + " |")
    for w in ["engine", "mni", "phantom"]:
        for n in [1, 2, 5]:
            o = ocray_at(w, n)
            if not o:
                continue
            cells = []
            for name in names:
                p = peer_at(w, n, name)
                cells.append(f"{p['s_per_frame']:.4f} | {p['s_per_frame']/o['s_per_frame']:.2f}×" if p else "failed | –")
            print(f"| {w} | {n} | {o['s_per_frame']:.4f} | " + " | ".join(cells) + " |")
    print()

if key:
    print("## Key comparison, interleaved rounds (N = 5, classic, shading off)\n")
    print("Median over rounds of each round's median; range in brackets. Ratio = peer ÷ ocray (medians).\n")
    rounds = sorted({r["round"] for r in key})
    print(f"Rounds: {len(rounds)}.\n")
    print("| workload | renderer | s/frame (median of rounds) | range | samples/s | ratio vs ocray |")
    print("| --- | --- | --- | --- | --- | --- |")
    for w in ["engine", "mni", "phantom"]:
        o = [r["s_per_frame"] for r in key if r["workload"] == w and r.get("renderer") == "ocray-cpu"]
        if not o:
            continue
        om = statistics.median(o)
        spf = next(r["spec_samples_per_frame"] for r in key if r["workload"] == w and r.get("renderer") == "ocray-cpu")
        print(f"| {w} | ocray-cpu | {om:.4f} | {min(o):.4f}–{max(o):.4f} | {spf/om:.3e} | 1 |")
        for name in sorted({r["peer"] for r in key if "peer" in r}):
            v = [r["s_per_frame"] for r in key if r["workload"] == w and r.get("peer") == name and r.get("ok")]
            if v:
                m = statistics.median(v)
                print(f"| {w} | {name} | {m:.4f} | {min(v):.4f}–{max(v):.4f} | {spf/m:.3e} | {m/om:.2f}× |")
    print()

if mem:
    print("## Peak resident memory (one process per workload, all 24 configurations, 1 frame each)\n")
    print("| workload | VmHWM | volume | image | budget (volume + image + 64 MiB) | within |")
    print("| --- | --- | --- | --- | --- | --- |")
    M = 1024 * 1024
    for r in mem:
        print(f"| {r['workload']} | {r['vm_hwm_bytes']/M:.1f} MiB | {r['volume_bytes']/M:.1f} MiB | {r['image_bytes']/M:.2f} MiB | {r['budget_bytes']/M:.1f} MiB | {'yes' if r['within_budget'] else 'NO'} |")
    print("\n(`/usr/bin/time -v` figures in memory.txt.)\n")

def check_table(rs, title):
    if not rs:
        return
    print(f"## {title}\n")
    print("| workload | N | correction | shading | max abs diff | mean abs diff | SPEC 9 tolerance | within | ≤ 1e-5 |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rs:
        print(f"| {r['workload']} | {r['N']} | {r['correction']} | {r['shading']} | {r['check_max_abs']:.2e} | {r['check_mean_abs']:.2e} | {r['check_tol']:.2e} | {'yes' if r['check_pass'] else 'NO'} | {'yes' if r['check_pass_1e-5'] else 'no'} |")
    worst = max(rs, key=lambda r: r["check_max_abs"])
    print(f"\nWorst: {worst['check_max_abs']:.2e} ({worst['workload']} N={worst['N']} {worst['correction']} shading {worst['shading']}); "
          f"{sum(r['check_pass'] for r in rs)}/{len(rs)} within SPEC 9's tolerance, {sum(r['check_pass_1e-5'] for r in rs)}/{len(rs)} within 1e-5.\n")
check_table(chk, "Accuracy: CPU frame vs f64 reference, central 64×64 rays, all four channels, early ray termination ON")
check_table(chk_off, "Accuracy: the same with early ray termination OFF")
EOF
log "wrote $OUT/summary.md"
cat "$OUT/summary.md"
