"""A model of ocray's cluster modes (docs/performance.md, "Cluster model"):
the time of a frame on P ranks from the single-rank time, the load
imbalance, the messages and bytes, a network's latency and bandwidth, and
the master's serial share. Prints the checks against a bench/cluster.sh
result file (default: the latest of bench/results/cluster.*.jsonl) and the
predictions for 24, 64 and 256 ranks.

    python3 bench/cluster_model.py [bench/results/cluster.ISA.jsonl]
"""
import glob
import json
import math
import os
import sys


def latest_result():
    """The cluster result file whose machine record is the newest."""
    files = glob.glob(os.path.join(os.path.dirname(__file__), "results", "cluster.*.jsonl"))

    def date(p):
        with open(p) as f:
            return json.loads(f.readline()).get("machine", {}).get("date", "")
    return max(files, key=date) if files else None
# Per-voxel single-thread cost at N = 5 from the engine's 1-rank static frame.
ENGINE_VOXELS = 256 * 256 * 128

NETWORKS = {"10 GbE": (20e-6, 1.25e9), "InfiniBand HDR": (2e-6, 12.5e9)}


def frame(mode, p, t1, image_px, tile=16, imbalance=1.1, alpha=20e-6, bw=1.25e9):
    """Seconds of a frame on p ranks."""
    image_bytes = image_px * 16  # I and T, f32 RGBA
    if mode == "static":
        # One gather: the root receives every band (P - 1 messages).
        return t1 / p * imbalance + (p - 1) * alpha + image_bytes / bw
    if mode == "interleaved":
        # The root receives every other rank's 8-row blocks, a message each.
        rows = math.isqrt(image_px)
        blocks = -(-rows // 8)
        return t1 / p * imbalance + blocks * (p - 1) / p * alpha + image_bytes / bw
    # dynamic: the master handles a request and a reply per tile; workers
    # P - 1; the master's serial share is its messages.
    tiles = image_px / (tile * tile)
    workers = max(p - 1, 1)
    compute = t1 / workers * 1.02  # tiles balance to ~2 %
    master = 2 * tiles * alpha + image_bytes / bw
    return max(compute, master) + alpha


def main():
    here = sys.argv[1] if len(sys.argv) > 1 else latest_result()
    rows = [r for r in map(json.loads, open(here)) if "machine" not in r] if here else []
    print(f"Checked against {os.path.relpath(here) if here else None} (shared-memory MPI: latency ~1 µs, ~5 GB/s):")
    base = {(r["volume"], r["correction"], r["mode"]): r["seconds"] for r in rows if r["ranks"] == 1}
    for r in rows:
        # The model covers the paper's modes (slabs gather P whole images).
        if r["ranks"] == 2 and r["volume"] == "engine" and r["mode"] != "slabs":
            t1 = base[(r["volume"], r["correction"], r["mode"])]
            mode = {"static": "static", "static-interleaved": "interleaved"}.get(r["mode"], "dynamic")
            tile = int(r["mode"].split(":")[1]) if ":" in r["mode"] else 16
            pred = frame(mode, 2, t1, 256 * 256, tile, r["imbalance"], 1e-6, 5e9)
            print(f"  {r['correction']:7} {r['mode']:18} P=2: predicted {pred:.4f} s, measured {r['seconds']:.4f} s")
    t1_voxel = None
    for r in rows:
        if r["volume"] == "engine" and r["mode"] == "static" and r["ranks"] == 1 and r["correction"] == "ctf":
            t1_voxel = r["seconds"] / ENGINE_VOXELS
    t1_voxel = t1_voxel or 0.08 / ENGINE_VOXELS
    print()
    print("| volume | network | mode | P = 24 | P = 64 | P = 256 |")
    print("|---|---|---|---:|---:|---:|")
    for side in (512, 1024):
        t1 = t1_voxel * side ** 3
        for net, (alpha, bw) in NETWORKS.items():
            for mode in ("static", "dynamic"):
                s = [t1 / frame(mode, p, t1, side * side, 16, 1.1, alpha, bw) for p in (24, 64, 256)]
                label = "static" if mode == "static" else "dynamic 16×16"
                print(f"| {side}³ (1 rank: {t1:.1f} s) | {net} | {label} | " + " | ".join(f"{x:.1f}" for x in s) + " |")


if __name__ == "__main__":
    main()
