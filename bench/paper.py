"""Lee & Newman, EGPGV 2008, reproduced with ocray: Tables 1 and 2 in the
paper's layout beside its figures, its claims checked, Figures 5 and 7, and
opacity and accuracy against N. Run by bench/paper.sh (which makes the venv
and builds ocray); writes OUT/REPORT.md and its pictures, and appends the
tables' rows to the result file given by --jsonl (its first line, the
machine record, is written by bench/paper.sh and heads the report).

Every render goes through `ocray batch` (one process per table and volume,
so a volume is loaded once and each setting's later frames are warm) and
`ocray-bench --check` (the f64 reference on a crop)."""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

OCRAY = "target/release/ocray"
BENCH = "target/release/ocray-bench"
CORRECTIONS = ["none", "classic", "ctf"]
NS = [2, 3, 4, 5]

# The paper's Tables 1 (CPU, Intel Core Duo 3.2 GHz) and 2 (GeForce 7950
# GT): seconds, columns Brain 1, Brain 2, Monkey, Head, Engine.
PAPER_COLUMNS = ["Brain 1", "Brain 2", "Monkey", "Head", "Engine"]
PAPER_T1 = {
    ("none", 2): [0.296, 0.548, 0.215, 0.392, 1.296], ("classic", 2): [2.020, 4.152, 0.646, 3.210, 3.513],
    ("ctf", 2): [0.533, 0.956, 0.296, 0.759, 1.525], ("none", 3): [0.386, 0.760, 0.238, 0.536, 2.573],
    ("classic", 3): [3.015, 6.213, 1.001, 4.814, 6.102], ("ctf", 3): [0.843, 1.524, 0.429, 1.181, 3.115],
    ("none", 4): [0.481, 1.175, 0.276, 0.728, 3.028], ("classic", 4): [4.006, 8.521, 1.245, 6.537, 7.764],
    ("ctf", 4): [0.873, 1.711, 0.493, 1.333, 3.525], ("none", 5): [0.700, 2.132, 0.351, 1.200, 3.688],
    ("classic", 5): [5.069, 11.217, 1.593, 8.512, 9.665], ("ctf", 5): [1.219, 2.987, 0.660, 2.189, 4.385],
}
PAPER_T2 = {
    ("none", 2): [0.0183, 0.0318, 0.0157, 0.0317, 0.0627], ("classic", 2): [0.0192, 0.0336, 0.0166, 0.0334, 0.0661],
    ("ctf", 2): [0.0199, 0.0349, 0.0172, 0.0346, 0.0687], ("none", 3): [0.0196, 0.0342, 0.0169, 0.0341, 0.0675],
    ("classic", 3): [0.0214, 0.0374, 0.0184, 0.0373, 0.0738], ("ctf", 3): [0.0220, 0.0385, 0.0190, 0.0383, 0.0760],
    ("none", 4): [0.0211, 0.0369, 0.0182, 0.0367, 0.0728], ("classic", 4): [0.0221, 0.0388, 0.0191, 0.0387, 0.0769],
    ("ctf", 4): [0.0257, 0.0446, 0.0208, 0.0451, 0.0879], ("none", 5): [0.0215, 0.0375, 0.0185, 0.0374, 0.0741],
    ("classic", 5): [0.0280, 0.0492, 0.0241, 0.0491, 0.0984], ("ctf", 5): [0.0329, 0.0599, 0.0268, 0.0581, 0.0994],
}


def datasets(shared):
    """The paper's columns with the nearest volumes here (no monkey CT)."""
    d = lambda f: os.path.abspath(os.path.join(shared, "data", f))  # noqa: E731
    t = lambda f: os.path.abspath(os.path.join(shared, "peers", "tfs", f))  # noqa: E731
    return [
        ("Brain 1", "256×256×72 MRI", d("T2w.nii.gz"), {"tf-preset": "mri-brain"}),
        ("Brain 2", "256×256×128 MRI", d("mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz"), {"tf": t("brain.json")}),
        ("Head", "256×256×128 CT", d("cthead_256x256x113_uint16.raw"), {"spacing": [1, 1, 2], "tf-preset": "ct-bone"}),
        ("Engine", "256³ CT", d("engine_256x256x128_uint8.raw"), {"tf": t("engine.json")}),
    ]


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw)


def batch(jobs, defaults, tmp, name):
    """Runs one manifest; returns its summary's jobs."""
    path = os.path.join(tmp, f"{name}.json")
    with open(path, "w") as f:
        json.dump({"defaults": defaults, "jobs": jobs}, f)
    summary = os.path.join(tmp, f"{name}.summary.json")
    run([OCRAY, "batch", path, "--summary", summary, "-q"])
    with open(summary) as f:
        return json.load(f)["jobs"]


def info(path, opts):
    """`dims` and `type` as `ocray info` prints them."""
    args = [OCRAY, "info", path]
    if "spacing" in opts:
        args += ["--spacing"] + [str(s) for s in opts["spacing"]]
    fields = dict(l.split(":", 1) for l in run(args).stdout.splitlines() if ":" in l)
    return f"{fields['dims'].strip()}, {fields['type'].strip()}"


def table(sets, tmp, backend, repeats, gpu_tables="on"):
    """{(column, correction, N): (seconds, gpu seconds or None, samples)}:
    the median of `repeats` frames after one warm-up frame per setting."""
    out = {}
    for col, _, path, opts in sets:
        jobs = []
        for c in CORRECTIONS:
            for n in NS:
                for r in range(repeats + 1):
                    jobs.append({"correction": c, "N": n, "output": os.path.join(tmp, f"{col}_{backend}_{c}_{n}_{r}.png")})
        defaults = dict(opts, volume=path, shading="off", backend=backend)
        if backend == "vulkan":
            defaults["gpu-mode"] = "fused"
            defaults["gpu-tables"] = gpu_tables
        res = batch(jobs, defaults, tmp, f"t_{backend}{gpu_tables}_{col.replace(' ', '')}")
        for i in range(0, len(res), repeats + 1):
            group = res[i + 1:i + repeats + 1]
            j = group[0]
            secs = statistics.median(g["seconds"] for g in group)
            gpu = None
            if j.get("gpu"):
                gpu = statistics.median(sum(s["total_s"] for s in g["gpu"] if s["stage"] != "upload") for g in group)
            out[(col, j["correction"], j["N"])] = (secs, gpu, j["samples"])
    return out


def table_md(title, ours, paper, sets, gpu_col=False):
    cols = [s[0] for s in sets]
    lines = [f"**{title}**", ""]
    head = "| correction | N | " + " | ".join(f"{c}: ocray | paper" for c in cols) + " | samples / frame (ocray) |"
    lines += [head, "|---|---:|" + "---:|---:|" * len(cols) + "---|"]
    for n in NS:
        for c in CORRECTIONS:
            cells = []
            for col in cols:
                secs, gpu, _ = ours[(col, c, n)]
                shown = f"{gpu:.4f} ({secs:.3f} wall)" if gpu_col and gpu is not None else f"{secs:.4f}"
                cells.append(f"{shown} | {paper[(c, n)][PAPER_COLUMNS.index(col)]}")
            samples = ", ".join(f"{ours[(col, c, n)][2]:,}" for col in cols)
            lines.append(f"| {'without' if c == 'none' else c} | {n} | " + " | ".join(cells) + f" | {samples} |")
    return "\n".join(lines)


def mean_alpha_curves(shared, tmp, sets):
    """Mean image alpha against N = 1..16 for the four corrections."""
    curves = {}
    for col, _, path, opts in sets:
        jobs = [{"correction": c, "N": n, "output": os.path.join(tmp, f"a_{col}_{c}_{n}.npy")}
                for c in ["none", "classic", "ctf-quadratic", "ctf"] for n in range(1, 17)]
        res = batch(jobs, dict(opts, volume=path), tmp, f"alpha_{col.replace(' ', '')}")
        for j in res:
            img = np.load(j["outputs"][0])
            curves.setdefault(col, {}).setdefault(j["correction"], []).append(float(img[..., 3].mean()))
    return curves


def accuracy_curves():
    """Max |CPU - f64 reference| on the 64×64 central crop against N."""
    ns = ",".join(str(n) for n in range(1, 17))
    out = run([BENCH, "--workload", "engine,mni", "-N", ns, "--shading", "on", "--frames", "1", "--check", "--json"]).stdout
    curves = {}
    for line in out.splitlines():
        r = json.loads(line)
        curves.setdefault(r["workload"], {}).setdefault(r["correction"], []).append((r["N"], r["check_max_abs"]))
    return curves


def plot(curves, acc, out):
    fig, axes = plt.subplots(1, len(curves) + 1, figsize=(5 * (len(curves) + 1), 4))
    for ax, (col, by) in zip(axes, curves.items()):
        for c, ys in by.items():
            ax.plot(range(1, 17), ys, marker="o", ms=3, label=c)
        ax.set_title(f"{col}: mean image alpha")
        ax.set_xlabel("N (samples per cell)")
        ax.legend()
    ax = axes[-1]
    for w, by in acc.items():
        for c, pts in by.items():
            pts.sort()
            ax.semilogy([p[0] for p in pts], [max(p[1], 1e-9) for p in pts], marker=".", label=f"{w} {c}")
    ax.axhline(1e-5, color="grey", ls="--", lw=1)
    ax.set_title("max |CPU - f64 reference| (shaded, 64² crop)")
    ax.set_xlabel("N")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


def cpu_vs_gpu(shared, tmp):
    """Figure 5's set on the CPU and on Vulkan: the largest difference."""
    with open("examples/fig5.json") as f:
        m = json.load(f)
    d = m["defaults"]
    d["volume"] = os.path.abspath(os.path.join("examples", d["volume"]))
    rows = []
    for c in CORRECTIONS:
        jobs = [{"correction": c, "backend": b, "output": os.path.join(tmp, f"g_{c}_{b}.npy")} for b in ["cpu", "vulkan"]]
        res = batch(jobs, d, tmp, f"gpu_{c}")
        a, b = (np.load(j["outputs"][0]) for j in res)
        diff = np.abs(a - b)
        rows.append((c, float(diff.max()), int((diff > 1e-6).sum()), diff.size))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default="../shared")
    ap.add_argument("--out", default="bench/paper")
    ap.add_argument("--repeats", type=int, default=int(os.environ.get("REPEATS", 4)))
    ap.add_argument("--gpu", type=int, default=int(os.environ.get("GPU", 1)))
    ap.add_argument("--jsonl", help="result file to append the tables' rows to (its first line the machine record)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    sets = datasets(a.shared)
    tmp = tempfile.mkdtemp(prefix="ocray-paper-")
    try:
        t1 = table(sets, tmp, "cpu", a.repeats)
        t2 = table(sets, tmp, "vulkan", max(1, a.repeats // 2)) if a.gpu else None
        t2p = table(sets, tmp, "vulkan", max(1, a.repeats // 2), "off") if a.gpu else None
        curves = mean_alpha_curves(a.shared, tmp, [s for s in sets if s[0] in ("Brain 2", "Engine")])
        acc = accuracy_curves()
        plot(curves, acc, os.path.join(a.out, "opacity_and_accuracy_vs_n.png"))
        for fig in ["fig5", "fig7"]:
            run([OCRAY, "batch", f"examples/{fig}.json", "-q"])
            shutil.copy(f"examples/out/{fig}/{fig}_compare.png", os.path.join(a.out, f"{fig}.png"))
        gpu_rows = cpu_vs_gpu(a.shared, tmp) if a.gpu else []
        devices = run([OCRAY, "devices"]).stdout.splitlines()[0] if a.gpu else "not run"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    write_report(a, sets, t1, t2, t2p, curves, acc, gpu_rows, devices)
    if a.jsonl:
        write_rows(a.jsonl, sets, t1, t2, t2p)


def write_rows(path, sets, t1, t2, t2p):
    """The tables' cells, one JSON object a line, appended to `path`."""
    files = {col: os.path.basename(p) for col, _, p, _ in sets}
    with open(path, "a") as f:
        for table, ours, paper in [("cpu", t1, PAPER_T1), ("gpu", t2, PAPER_T2), ("gpu_tables_off", t2p, PAPER_T2)]:
            if not ours:
                continue
            for n in NS:
                for c in CORRECTIONS:
                    for col, _, _, _ in sets:
                        secs, gpu, samples = ours[(col, c, n)]
                        r = {"table": table, "volume": col, "file": files[col], "correction": c, "N": n}
                        if gpu is not None:
                            r["gpu_seconds"] = gpu
                        r.update({"seconds": secs, "samples": samples,
                                  "paper_seconds": paper[(c, n)][PAPER_COLUMNS.index(col)]})
                        f.write(json.dumps(r) + "\n")


def machine_line(a):
    """The machine record (the first line of --jsonl) in words."""
    m = {}
    if a.jsonl and os.path.exists(a.jsonl):
        with open(a.jsonl) as f:
            m = json.loads(f.readline()).get("machine", {})
    if not m:
        return f"{os.cpu_count()} cores"
    dirty = " (dirty)" if m.get("dirty") else ""
    return (f"{m.get('cpu')}, ISA {m.get('isa')}, {m.get('cores')} cores, {m.get('mem_gib')} GiB, "
            f"{m.get('date')}, git {m.get('git')}{dirty}")


def write_report(a, sets, t1, t2, t2p, curves, acc, gpu_rows, devices):
    L = [
        "# Lee & Newman (EGPGV 2008) reproduced with ocray",
        "",
        f"Generated by `bench/paper.sh`. Machine: {machine_line(a)}; Vulkan device: {devices}. "
        "Every number below comes from this run; the tables' cells are also in `bench/results/paper.ISA.jsonl`.",
        "",
        "Settings: the axis view +z, shading off (the paper times ray composition alone), ERT and skipping on "
        "(they never change the image), each cell the median of "
        f"{a.repeats} frames after one warm-up frame in one `ocray batch` process per volume; ocray's `seconds` is "
        "the whole frame (interpolation, classification, correction, composition).",
        "",
        "Volumes standing in for the paper's (there is no monkey CT in `../shared/data`, so that column is left out):",
        "",
        "| paper | paper's size | here | its size, type | TF |",
        "|---|---|---|---|---|",
    ]
    for col, size, path, opts in sets:
        tf = opts.get("tf-preset") or os.path.basename(opts.get("tf", ""))
        L.append(f"| {col} | {size} | `{os.path.basename(path)}`{' (spacing 1 1 2)' if 'spacing' in opts else ''} | {info(path, opts)} | {tf} |")
    L += ["", "## Table 1: CPU", "", table_md(f"Seconds a frame, ocray CPU ({os.cpu_count()} threads) | the paper's Intel Core Duo 3.2 GHz", t1, PAPER_T1, sets), ""]
    if t2:
        L += ["## Table 2: GPU", "", table_md(f"GPU seconds a frame (sum of the frame's timestamps, upload of the resident volume excluded; wall in brackets), ocray Vulkan `fused` with the exact tables (`--gpu-tables on`, the default) on {devices} | the paper's GeForce 7950 GT", t2, PAPER_T2, sets, gpu_col=True), "",
              table_md(f"The same with the paper's per-sample pipeline (`--gpu-tables off`: the TF searched and the correction solved per sample) | the paper's GeForce 7950 GT", t2p, PAPER_T2, sets, gpu_col=True), ""]
    L += ["## The paper's claims, checked", ""]
    cols = [s[0] for s in sets]
    def ratios(which):
        return [t1[(c, "classic", n)][0] / t1[(c, "ctf", n)][0] for c in which for n in NS]
    small = [s[0] for s in sets if s[0] in ("Brain 2", "Engine")]
    wide = [s[0] for s in sets if s[0] not in small]
    r8, r16 = ratios(small), ratios(wide)
    L += [f"1. **CPU: CTF about 2–4× faster than classic.** Not so in ocray. Volumes of at most 256 stored values "
          f"({', '.join(small)}, 8-bit): classic / CTF = {min(r8):.2f}–{max(r8):.2f}×, the same speed: both corrections "
          "come from exact tables built once per frame (the classic root baked into the per-sample table, the CTF "
          "factor per pair of stored values), so neither is paid per sample and the paper's gap, the classic N-th "
          f"root per sample, is gone. Wider ranges ({', '.join(wide)}, 16-bit): classic / CTF = "
          f"{min(r16):.2f}–{max(r16):.2f}×, CTF slower: a pair table would be too large, so the CTF root is solved "
          "per ray and cell (vectorised Newton), while the classic root stays baked into the per-sample table.", ""]
    soft = "llvmpipe" in devices
    if t2:
        def over(t, c, n, which):
            return [(t[(col, c, n)][1] or t[(col, c, n)][0]) / (t[(col, "none", n)][1] or t[(col, "none", n)][0]) - 1 for col in which]

        def span(t, n, which):
            o = over(t, "classic", n, which) + over(t, "ctf", n, which)
            return f"{100 * min(o):+.0f} … {100 * max(o):+.0f} %"
        L += [f"2. **GPU: correction costs 5 % (N = 2) to 40 % (N = 5) over none.** ocray on {devices}, the paper's "
              f"per-sample pipeline: {span(t2p, 2, cols)} at N = 2, {span(t2p, 5, cols)} at N = 5 (the classic root and the "
              f"CTF root's Newton steps paid per sample and cell{' on a CPU Vulkan' if soft else ''}). With the exact tables: 8-bit volumes "
              f"({', '.join(small)}) {span(t2, 2, small)} at N = 2, {span(t2, 5, small)} at N = 5 (the correction is a "
              f"lookup); 16-bit volumes ({', '.join(wide)}) {span(t2, 2, wide)} at N = 2, {span(t2, 5, wide)} at N = 5: "
              "there `none` and `classic` come from the q-table while CTF still solves its root per cell in the shader "
              "(no pair table for ranges beyond 256 values), so the correction's share grows.", ""]
        vs_paper = [PAPER_T1[(c, n)][PAPER_COLUMNS.index(col)] / t1[(col, c, n)][0] for col in cols for c in CORRECTIONS for n in NS]
        sp_c = [t1[(col, "classic", n)][0] / t2[(col, "classic", n)][0] for col in cols for n in NS]
        sp_t = [t1[(col, "ctf", n)][0] / t2[(col, "ctf", n)][0] for col in cols for n in NS]
        L += [f"3. **The GPU about 100× (classic) and 30× (CTF) faster than the CPU.** Here CPU / GPU wall time = "
              f"{min(sp_c):.3f}–{max(sp_c):.3f} (classic), {min(sp_t):.3f}–{max(sp_t):.3f} (CTF)"
              + (f": the only Vulkan device is lavapipe, a software rasteriser on the same {os.cpu_count()} cores, so the "
                 "'GPU' is the CPU running SPIR-V; and ocray's " if soft else f" on {devices}; ocray's ")
              + f"CPU frames are {min(vs_paper):.0f}–{max(vs_paper):.0f}× shorter than the paper's CPU times (on volumes of "
              "comparable, not equal, size). Figures on a real GPU (`bench/device.sh`) are in `docs/performance.md`.", ""]
        worst = max(r[1] for r in gpu_rows)
        L += [f"4. **CPU and GPU images differ only at the 6th decimal.** Figure 5's set (CT head, N = 5), CPU against "
              f"Vulkan `fused`, colour and alpha as float32 (`.npy`): the largest difference is {worst:.1e} "
              "(" + "; ".join(f"{c}: {m:.1e}, {k} of {s} values above 1e-6" for c, m, k, s in gpu_rows) + ").", ""]
    L += ["## Figures 5 and 7", "",
          "Figure 5: the CT head, N = 5, ct-bone, seen from the front (`examples/fig5.json`): none, classic, CTF and "
          "|classic − CTF| scaled. Figure 7: the engine along 1,0.6,2 (`examples/fig7.json`).", "",
          "![Figure 5](fig5.png)", "", "![Figure 7](fig7.png)", "",
          "## Opacity and accuracy against N", "",
          "Left: mean image alpha against N = 1..16 (shading on, +z): without correction the image grows more "
          "opaque as N grows (the over-compositing the paper corrects); classic, CTF-quadratic and CTF stay level. "
          "Right: the largest difference from the f64 reference on the central 64×64 rays, every correction, shaded; "
          "the dashed line is the 1e-5 the tests hold.", "",
          "![opacity and accuracy against N](opacity_and_accuracy_vs_n.png)", ""]
    worst = max((d, n, w, c) for w, by in acc.items() for c, pts in by.items() for n, d in pts)
    over = sorted({n for w, by in acc.items() for c, pts in by.items() for n, d in pts if d > 1e-5})
    L.append(f"- Largest difference from the f64 reference: {worst[0]:.1e} ({worst[2]}, {worst[3]}, N = {worst[1]}); "
             + (f"above 1e-5 at N = {', '.join(map(str, over))} (float32 compositing of N·cells samples: the error grows "
                "with N; the conformance suite and the tests stop at N = 8)." if over else "within 1e-5 at every N."))
    for col, by in curves.items():
        L.append(f"- {col}: mean alpha N = 1 → 16: " + ", ".join(f"{c} {ys[0]:.4f} → {ys[-1]:.4f} ({ys[-1] - ys[0]:+.4f})" for c, ys in by.items()))
    L.append("")
    with open(os.path.join(a.out, "REPORT.md"), "w") as f:
        f.write("\n".join(L))
    print("\n".join(L))


if __name__ == "__main__":
    main()
