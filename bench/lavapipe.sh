#!/usr/bin/env bash
# The Vulkan backend on lavapipe (Mesa's software Vulkan, on this machine's
# cores) next to the CPU backend, in one run: fused and slices, each with
# the exact tables (`--gpu-tables on`, the default) and with the paper's
# per-sample pipeline (`--gpu-tables off`), on the engine and the phantom
# at N = 1 and 5, classic and CTF, shading off and on. No validation layer
# while timing. Writes bench/results/lavapipe.jsonl and lavapipe.md (the
# ratio to the CPU against the goal of 5x). Run on a quiet box.
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED=${SHARED:-../shared}
FRAMES=${FRAMES:-2}
BIN=${CARGO_TARGET_DIR:-target}/release/ocray-bench
OUT=bench/results
RES="$OUT/lavapipe.jsonl"
common=(--workload engine,phantom -N 1,5 --correction classic,ctf --shading off,on --json --shared "$SHARED")
: > "$RES"
"$BIN" --backend cpu --frames 5 "${common[@]}" 2>/dev/null | sed 's/^{/{"run": "cpu", /' >> "$RES"
for mode in fused slices; do
  for tables in on off; do
    "$BIN" --backend vulkan --gpu-mode "$mode" --gpu-tables "$tables" --frames "$FRAMES" "${common[@]}" 2>/dev/null \
      | sed "s/^{/{\"run\": \"$mode tables $tables\", /" >> "$RES"
  done
done
python3 - "$RES" > "$OUT/lavapipe.md" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
key = lambda r: (r["workload"], r["N"], r["correction"], r["shading"])
runs = ["cpu", "fused tables on", "slices tables on", "fused tables off", "slices tables off"]
by = {(r["run"],) + key(r): r["s_per_frame"] for r in rows}
print("| workload | N | correction | shading | CPU s | " + " | ".join(f"{r} s (× CPU)" for r in runs[1:]) + " |")
print("|---|---:|---|---|---:|" + "---:|" * (len(runs) - 1))
for k in sorted({key(r) for r in rows}):
    cpu = by.get(("cpu",) + k)
    cells = []
    for run in runs[1:]:
        v = by.get((run,) + k)
        cells.append("" if v is None or cpu is None else f"{v:.4f} ({v / cpu:.1f}×{' ✓' if v <= 5 * cpu else ''})")
    print(f"| {k[0]} | {k[1]} | {k[2]} | {k[3]} | {cpu:.4f} | " + " | ".join(cells) + " |")
PY
cat "$OUT/lavapipe.md"
