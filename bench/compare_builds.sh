#!/usr/bin/env bash
# Two builds of ocray-bench on the same axis-view work, interleaved in
# repeats so both see the same box: did a change make anything slower?
#
#   bench/compare_builds.sh OLD_BIN NEW_BIN [LABEL]
#
# e.g. after `git worktree add /tmp/old <commit> && (cd /tmp/old && cargo
# build --release --bin ocray-bench)`:
#   bench/compare_builds.sh /tmp/old/target/release/ocray-bench target/release/ocray-bench
#
# Environment: SHARED (default ../shared), FRAMES (5), REPEATS (3),
# WORKLOADS (engine,mni,phantom), NS (1,5), VIEW_DIR (an oblique direction;
# default the +z view), OCRAY_ISA (avx2 passes --isa baseline to both
# builds; unset, neither gets --isa, which builds before it lack). A
# development check, not a benchmark of record: it writes
# ${COMPARE_DIR:-/tmp/ocray-compare}/LABEL.$ISA.jsonl (machine record first) and
# prints the table; nothing under bench/results.
set -euo pipefail
cd "$(dirname "$0")/.."
OLD=$1
NEW=$2
LABEL=${3:-before_after}
BENCH_RESULTS=${COMPARE_DIR:-/tmp/ocray-compare}
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-5}
REPEATS=${REPEATS:-3}
WORKLOADS=${WORKLOADS:-engine,mni,phantom}
NS=${NS:-1,5}
extra=()
[ -n "${OCRAY_ISA:-}" ] && extra+=("${ISA_ARGS[@]}")
[ -n "${VIEW_DIR:-}" ] && extra+=(--view-dir "$VIEW_DIR")
J=$(results_open "$LABEL" command="bench/compare_builds.sh" old="$OLD" new="$NEW" frames="$FRAMES" repeats="$REPEATS")
for repeat in $(seq "$REPEATS"); do
  for which in old new; do
    bin=$OLD
    [ "$which" = new ] && bin=$NEW
    echo "compare_builds.sh: repeat $repeat, $which" >&2
    "$bin" --shared "$SHARED" --workload "$WORKLOADS" -N "$NS" --correction classic,ctf --shading off,on \
      --frames "$FRAMES" "${extra[@]}" --json | sed "s/^{/{\"build\": \"$which\", \"repeat\": $repeat, /" >> "$J"
  done
done
results_close "$LABEL"
python3 - "$(results_file "$LABEL")" <<'EOF'
import json, statistics, sys
t = {}
lines = open(sys.argv[1]).readlines()
m = json.loads(lines[0])["machine"]
for l in lines[1:]:
    r = json.loads(l)
    k = (r["workload"], r["N"], r["correction"], r["shading"])
    t.setdefault(k, {}).setdefault(r["build"], []).append(r["s_per_frame"])
print(f"{m['cpu']}, ISA {m['isa']}, {m['cores']} cores, git {m['git']}, load {m['loadavg_start']} → {m['loadavg_end']}; "
      "medians of the repeats' medians.\n")
print("| workload | N | correction | shading | old s | new s | new / old |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for k in sorted(t):
    o, n = statistics.median(t[k]["old"]), statistics.median(t[k]["new"])
    print(f"| {k[0]} | {k[1]} | {k[2]} | {k[3]} | {o:.4f} | {n:.4f} | {n / o:.2f} |")
EOF
