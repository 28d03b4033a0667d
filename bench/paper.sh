#!/usr/bin/env bash
# The paper (Lee & Newman, EGPGV 2008) reproduced: Tables 1 (CPU) and 2
# (GPU: whatever Vulkan device there is, lavapipe on a machine without a
# GPU), its claims checked, Figures 5 and 7, and opacity / accuracy against
# N, written to bench/paper/REPORT.md and its pictures; the tables' rows
# also to bench/results/paper.$ISA.jsonl (machine record first), and the
# tables of docs/performance.md rewritten.
#   bench/paper.sh            REPEATS=4 (timed frames per cell), GPU=0 to skip Table 2
# Needs python3-venv; makes a venv with numpy and matplotlib (PyPI) in
# ${XDG_CACHE_HOME:-~/.cache}/ocray-paper once. Run on a quiet box.
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/lib/machine.sh
SHARED=${SHARED:-../shared}
VENV=${XDG_CACHE_HOME:-$HOME/.cache}/ocray-paper
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q -r bench/paper/requirements.txt
fi
cargo build --release --bins -q
DEVICE=not-run
if [ "${GPU:-1}" != 0 ]; then DEVICE=$(target/release/ocray devices 2> /dev/null | head -n1 || true); fi
J=$(results_open paper command="bench/paper.sh" repeats="${REPEATS:-4}" vulkan_device="${DEVICE:-unknown}")
"$VENV/bin/python" bench/paper.py --shared "$SHARED" --out bench/paper --jsonl "$J" "$@"
results_close paper
results_tables paper
