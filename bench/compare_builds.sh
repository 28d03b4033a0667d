#!/usr/bin/env bash
# Two builds of ocray-bench on the same axis-view work, interleaved in
# rounds so both see the same box: did a change make anything slower?
#
#   bench/compare_builds.sh OLD_BIN NEW_BIN [LABEL]
#
# e.g. after `git worktree add /tmp/old <commit> && (cd /tmp/old && cargo
# build --release --bin ocray-bench)`:
#   bench/compare_builds.sh /tmp/old/target/release/ocray-bench target/release/ocray-bench
#
# Environment: SHARED (default ../shared), FRAMES (5), ROUNDS (3),
# WORKLOADS (engine,mni,phantom), NS (1,5). Writes
# bench/results/builds_LABEL.jsonl and builds_LABEL.md.
set -euo pipefail
cd "$(dirname "$0")/.."
OLD=$1
NEW=$2
LABEL=${3:-before_after}
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-5}
ROUNDS=${ROUNDS:-3}
WORKLOADS=${WORKLOADS:-engine,mni,phantom}
NS=${NS:-1,5}
OUT=bench/results
mkdir -p "$OUT"
J=$OUT/builds_$LABEL.jsonl
: > "$J"
for round in $(seq "$ROUNDS"); do
  for which in old new; do
    bin=$OLD
    [ "$which" = new ] && bin=$NEW
    echo "compare_builds.sh: round $round, $which" >&2
    "$bin" --shared "$SHARED" --workload "$WORKLOADS" -N "$NS" --correction classic,ctf --shading off,on \
      --frames "$FRAMES" --json | sed "s/^{/{\"build\": \"$which\", \"round\": $round, /" >> "$J"
  done
done
python3 - "$J" "$(git rev-parse --short HEAD)" "$(cut -d' ' -f1-3 /proc/loadavg)" > "$OUT/builds_$LABEL.md" <<'EOF'
import json, statistics, sys
t = {}
for l in open(sys.argv[1]):
    r = json.loads(l)
    k = (r["workload"], r["N"], r["correction"], r["shading"])
    t.setdefault(k, {}).setdefault(r["build"], []).append(r["s_per_frame"])
print(f"Axis view +z, medians of the per-round medians; git {sys.argv[2]}, load at end {sys.argv[3]}.\n")
print("| workload | N | correction | shading | old s | new s | new / old |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for k in sorted(t):
    o, n = statistics.median(t[k]["old"]), statistics.median(t[k]["new"])
    print(f"| {k[0]} | {k[1]} | {k[2]} | {k[3]} | {o:.4f} | {n:.4f} | {n / o:.2f} |")
EOF
echo "compare_builds.sh: wrote $J and $OUT/builds_$LABEL.md" >&2
