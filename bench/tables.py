#!/usr/bin/env python3
"""The figure tables of docs/performance.md, from bench/results/*.jsonl.

Every result file is bench/results/NAME.ISA.jsonl: its first line the
machine record ({"machine": {...}}), then one JSON object a row. This script
writes one section per benchmark (NAME), with a table per instruction set,
each headed by its machine, between the markers

    <!-- tables:begin -->
    <!-- tables:end -->

of docs/performance.md; everything outside them is left as it is.

    python3 bench/tables.py            rewrite the tables
    python3 bench/tables.py --check    exit 1 if the tables are not what the results give
    python3 bench/tables.py --print NAME...   print those benchmarks' sections

Standard library only.
"""

import argparse
import glob
import json
import os
import statistics
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "bench", "results")
DOC = os.path.join(ROOT, "docs", "performance.md")
BEGIN = "<!-- tables:begin -->"
END = "<!-- tables:end -->"
ISA_ORDER = ["avx512", "avx2", "avx2-forced"]
WORKLOADS = ["phantom", "engine", "mni", "dense", "head"]
CORRECTIONS = ["none", "classic", "ctf-quadratic", "ctf"]
DASH = "–"


def med(v):
    return statistics.median(v) if v else None


def s4(x):
    return DASH if x is None else f"{x:.4f}"


def ratio(a, b):
    return DASH if a is None or b is None or b == 0 else f"{a / b:.1f}×"


def wkey(w):
    return (WORKLOADS.index(w) if w in WORKLOADS else len(WORKLOADS), w)


def ckey(c):
    return (CORRECTIONS.index(c) if c in CORRECTIONS else len(CORRECTIONS), c)


def shading(r):
    s = r.get("shading")
    return s if isinstance(s, str) else ("on" if s else "off")


def table(head, rows):
    """A markdown table; columns with nothing in any row are left out."""
    keep = [i for i in range(len(head)) if not rows or any(str(r[i]) != DASH for r in rows)]
    head = [head[i] for i in keep]
    rows = [[r[i] for i in keep] for r in rows]
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return out


# ---- one renderer per benchmark: rows (without the machine record) -> lines


def axis(rows):
    """s/frame and SPEC samples/s per correction; cells skipped (classic, else the first)."""
    corrs = sorted({r["correction"] for r in rows}, key=ckey)
    by = {(r["workload"], r["N"], shading(r), r["correction"]): r for r in rows}
    keys = sorted({k[:3] for k in by}, key=lambda k: (wkey(k[0]), k[2], k[1]))
    out = []
    for w, n, sh in keys:
        cells = []
        for c in corrs:
            r = by.get((w, n, sh, c))
            cells.append(DASH if r is None else f"{r['s_per_frame']:.4f} s, {r['samples_per_s'] / 1e9:.2f} G/s")
        skip = by.get((w, n, sh, "classic")) or by[(w, n, sh, next(c for c in corrs if (w, n, sh, c) in by))]
        cells.append(f"{skip['skipped_pct']:.1f} %" if skip.get("skipped_pct") is not None else DASH)
        out.append([w, n, sh] + cells)
    return table(["workload", "N", "shading"] + corrs + ["skipped"], out)


def check(rows):
    groups = {}
    for r in rows:
        groups.setdefault(("on" if r["ert"] else "off", r["correction"]), []).append(r)
    out = []
    for (ert, c) in sorted(groups, key=lambda k: (k[0] != "on", ckey(k[1]))):
        g = groups[(ert, c)]
        worst = max(g, key=lambda r: r["check_max_abs"])
        out.append([ert, c, len(g), f"{worst['check_max_abs']:.1e} ({worst['workload']}, N = {worst['N']}, shading {shading(worst)})",
                    f"{max(r['check_mean_abs'] for r in g):.1e}", f"{sum(r['check_pass'] for r in g)}/{len(g)}",
                    f"{sum(r['check_pass_1e-5'] for r in g)}/{len(g)}"])
    return table(["ERT", "correction", "configurations", "largest max abs diff (where)", "largest mean abs diff",
                  "within SPEC 9", "within 1e-5"], out)


def memory(rows):
    M = 1024 * 1024
    out = []
    for r in rows:
        rss = r.get("time_max_rss_kib")
        out.append([r["workload"], f"{r['vm_hwm_bytes'] / M:.1f}", DASH if rss is None else f"{rss / 1024:.1f}",
                    f"{r['volume_bytes'] / M:.1f}", f"{r['image_bytes'] / M:.2f}", f"{r['budget_bytes'] / M:.1f}",
                    "yes" if r["within_budget"] else "NO"])
    return table(["workload", "VmHWM MiB", "max RSS MiB (time -v)", "volume MiB", "image MiB",
                  "budget MiB (volume + image + 64)", "within"], out)


def versus(rows):
    out = []
    for r in rows:
        vp = r.get("volpack_s")
        out.append([r["workload"], r["N"], r["shading"], s4(r["vtk_s"]), s4(vp), s4(r["oneshot_s"]),
                    s4(r.get("index_s")), s4(r["warm_s"]),
                    ratio(r["vtk_s"], r["oneshot_s"]), ratio(r["vtk_s"], r["warm_s"]),
                    ratio(vp, r["oneshot_s"]), ratio(vp, r["warm_s"])])
    return table(["workload", "N", "shading", "VTK s", "VolPack s", "ocray one-shot s", "ocray index s", "ocray warm s",
                  "VTK / one-shot", "VTK / warm", "VolPack / one-shot", "VolPack / warm"], out)


def peers(rows):
    names = []
    for r in rows:
        if r["peer"] not in names:
            names.append(r["peer"])
    by = {(r["workload"], r["N"], r["peer"]): r for r in rows}
    out = []
    for w, n in sorted({(r["workload"], r["N"]) for r in rows}, key=lambda k: (wkey(k[0]), k[1])):
        cells = []
        for p in names:
            r = by.get((w, n, p))
            cells.append(DASH if r is None else (f"{r['s_per_frame']:.4f}" if r.get("ok") else "failed"))
        out.append([w, n] + cells)
    return table(["workload", "N"] + [f"{p} s" for p in names], out)


def key(rows):
    out = []
    for w in sorted({r["workload"] for r in rows}, key=wkey):
        mine = [r for r in rows if r["workload"] == w and r.get("renderer") == "ocray-cpu"]
        if not mine:
            continue
        o = [r["s_per_frame"] for r in mine]
        om, spf = med(o), mine[0]["spec_samples_per_frame"]
        out.append([w, "ocray-cpu", f"{om:.4f}", f"{min(o):.4f}–{max(o):.4f}", f"{spf / om / 1e9:.2f} G", "1"])
        for p in sorted({r["peer"] for r in rows if "peer" in r}):
            v = [r["s_per_frame"] for r in rows if r["workload"] == w and r.get("peer") == p and r.get("ok")]
            if v:
                m = med(v)
                out.append([w, p, f"{m:.4f}", f"{min(v):.4f}–{max(v):.4f}", f"{spf / m / 1e9:.2f} G", f"{m / om:.1f}×"])
    return table(["workload", "renderer", "s/frame (median of repeats)", "range", "SPEC samples/s", "× ocray"], out)


def oblique(rows):
    vtk, warm, one, chk = {}, {}, {}, {}
    for r in rows:
        if r.get("check"):
            chk[(r["workload"], r["N"], r["correction"], shading(r))] = r.get("check_max_abs")
        elif r.get("renderer") == "vtk-fixedpoint":
            vtk.setdefault((r["workload"], r["N"], shading(r)), []).append(r["s_per_frame"])
        elif r.get("renderer") == "ocray-oneshot":
            one.setdefault((r["workload"], r["N"], r["correction"], shading(r)), []).append(r["seconds"])
        elif "s_per_frame" in r:
            warm.setdefault((r["workload"], r["N"], r["correction"], shading(r)), []).append(r["s_per_frame"])
    keys = sorted({k[:2] + k[3:] for k in warm}, key=lambda k: (wkey(k[0]), k[1], k[2]))
    out = []
    for w, n, sh in keys:
        t = med(vtk.get((w, n, sh), []))
        cells = []
        for c in ["classic", "ctf"]:
            a = med(warm.get((w, n, c, sh), []))
            cells += [s4(a), s4(med(one.get((w, n, c, sh), []))), ratio(t, a)]
        d = [chk.get((w, n, c, sh)) for c in ["classic", "ctf"]]
        ds = DASH if d == [None, None] else " / ".join(DASH if x is None else f"{x:.1e}" for x in d)
        out.append([w, n, sh, s4(t)] + cells + [ds])
    return table(["workload", "N", "shading", "VTK s", "classic warm s", "one-shot s", "VTK / warm",
                  "ctf warm s", "one-shot s", "VTK / warm", "max diff vs f64 (classic / ctf)"], out)


def oneshot(rows):
    out = []
    for r in rows:
        out.append([r["workload"], r["N"], r["correction"], r["shading"], s4(r["oneshot_s"]),
                    s4(r.get("oneshot_setup_s")), s4(r["warm_s"]), f"{r['oneshot_s'] / r['warm_s']:.2f}",
                    s4(r["batch_first_s"]), s4(r["batch_s"]), f"{r['batch_s'] / r['warm_s']:.2f}"])
    return table(["workload", "N", "correction", "shading", "one-shot s", "of it set-up s", "warm s", "one-shot / warm",
                  "batch first s", "batch s", "batch / warm"], out)


def lavapipe(rows):
    runs = []
    for r in rows:
        if r["run"] not in runs:
            runs.append(r["run"])
    others = [x for x in runs if x != "cpu"]
    by = {(r["run"], r["workload"], r["N"], r["correction"], shading(r)): r["s_per_frame"] for r in rows}
    keys = sorted({k[1:] for k in by}, key=lambda k: (wkey(k[0]), k[1], ckey(k[2]), k[3]))
    out = []
    for k in keys:
        cpu = by.get(("cpu",) + k)
        cells = []
        for run in others:
            v = by.get((run,) + k)
            cells.append(DASH if v is None else f"{v:.4f}" + ("" if cpu is None else f" ({v / cpu:.1f}×)"))
        out.append(list(k) + [s4(cpu)] + cells)
    cpu_any = any(k[0] == "cpu" for k in by)
    return table(["workload", "N", "correction", "shading", "CPU s"] + [f"{x} s" + (" (× CPU)" if cpu_any else "") for x in others],
                 out)


def gpu(rows):
    """Seconds and SPEC samples/s per Vulkan mode ("run")."""
    runs = []
    for r in rows:
        if r["run"] not in runs:
            runs.append(r["run"])
    by = {(r["run"], r["workload"], r["N"], r["correction"], shading(r)): r for r in rows}
    keys = sorted({k[1:] for k in by}, key=lambda k: (wkey(k[0]), k[1], ckey(k[2]), k[3]))
    out = []
    for k in keys:
        cells = []
        for run in runs:
            r = by.get((run,) + k)
            cells += [DASH, DASH] if r is None else [f"{r['s_per_frame'] * 1e3:.3f}", f"{r['samples_per_s'] / 1e9:.2f} G"]
        out.append(list(k) + cells)
    return table(["workload", "N", "correction", "shading"] + [h for run in runs for h in (f"{run} ms", "SPEC samples/s")], out)


def cluster_goal(rows):
    out = []
    for corr in sorted({r["correction"] for r in rows}, key=ckey):
        for mode in sorted({r["mode"] for r in rows}, key=lambda m: ["static", "static-interleaved", "dynamic:8", "dynamic:16"].index(m)
                           if m in ["static", "static-interleaved", "dynamic:8", "dynamic:16"] else 9):
            w = 1 if mode.startswith("dynamic") else 2
            sel = lambda p: [r for r in rows if r["correction"] == corr and r["mode"] == mode and r["ranks"] == p]  # noqa: E731
            if not sel(1) or not sel(2):
                continue
            t1 = min(r["seconds"] for r in sel(1))
            best2 = min(sel(2), key=lambda r: r["seconds"])
            sp = t1 / best2["seconds"]
            medr = med([r["seconds"] for r in sel(1)]) / med([r["seconds"] for r in sel(2)]) / w
            spread = ", ".join(f"{r['seconds']:.4f}" for r in sorted(sel(2), key=lambda r: r.get("repeat", 0)))
            out.append([corr, mode, f"{t1:.4f}", f"{best2['seconds']:.4f}", f"{sp:.2f}", f"{100 * sp / w:.0f} %",
                        f"{100 * medr:.0f} %", f"{best2['imbalance']:.2f}", spread])
    return table(["correction", "mode", "T(1) s", "T(2) s", "speed-up", "efficiency", "median repeat's efficiency",
                  "imbalance at P = 2", "T(2) over the repeats"], out)


def cluster(rows):
    ranks = sorted({r["ranks"] for r in rows})
    base = {(r["volume"], r["correction"], r["mode"]): r["seconds"] for r in rows if r["ranks"] == 1}
    by = {(r["volume"], r["correction"], r["mode"], r["ranks"]): r for r in rows}
    keys = []
    for r in rows:
        k = (r["volume"], r["correction"], r["mode"])
        if k not in keys:
            keys.append(k)
    out = []
    for k in keys:
        cells = []
        for p in ranks[1:]:
            r = by.get(k + (p,))
            if r is None or k not in base:
                cells.append(DASH)
                continue
            sp = base[k] / r["seconds"]
            workers = p - 1 if k[2].startswith("dynamic") else p
            cells.append(f"{r['seconds']:.4f}, {sp:.2f}× ({100 * sp / workers:.0f} %){'*' if r.get('oversubscribed') else ''}")
        out.append(list(k) + [s4(base.get(k))] + cells)
    return table(["volume", "correction", "mode", "T(1) s"] + [f"P = {p}: s, speed-up (efficiency)" for p in ranks[1:]], out)


def paper(rows):
    out = []
    for tab, title in [("cpu", "Table 1, CPU: seconds a frame, ocray | the paper's Intel Core Duo 3.2 GHz"),
                       ("gpu", "Table 2, GPU: GPU seconds a frame (Vulkan `fused`, exact tables), ocray | "
                               "the paper's GeForce 7950 GT")]:
        sel = [r for r in rows if r["table"] == tab]
        if not sel:
            continue
        cols = []
        for r in sel:
            if r["volume"] not in cols:
                cols.append(r["volume"])
        by = {(r["volume"], r["correction"], r["N"]): r for r in sel}
        body = []
        for n in sorted({r["N"] for r in sel}):
            for c in sorted({r["correction"] for r in sel}, key=ckey):
                cells = []
                for col in cols:
                    r = by.get((col, c, n))
                    ours = None if r is None else (r.get("gpu_seconds") if r.get("gpu_seconds") is not None else r["seconds"])
                    cells += [s4(ours), DASH if r is None else f"{r['paper_seconds']:g}"]
                body.append(["without" if c == "none" else c, n] + cells)
        out += [f"*{title}*", ""] + table(["correction", "N"] + [h for col in cols for h in (f"{col}: ocray", "paper")], body) + [""]
    return out[:-1]


def views(rows):
    # ocray: the best of a repeat's processes, then the median over repeats;
    # VTK: the median over repeats of its medians.
    best, vtk = {}, {}
    for r in rows:
        k = (r["bench"], r["workload"], r["variant"])
        if r["renderer"] == "ocray":
            best.setdefault(k, {}).setdefault(r["repeat"], []).append(r["seconds"])
        else:
            vtk.setdefault(k, []).append(r["s_per_frame"])
    o = {k: med([min(v) for v in reps.values()]) for k, reps in best.items()}
    t = {k: med(v) for k, v in vtk.items()}
    out = ["*MIP along +z (goal: VTK / ocray ≥ 5)*", ""]
    body = []
    for w in ["engine", "mni"]:
        for n in [1, 5]:
            k = ("mip", w, f"N{n}")
            if k in o:
                body.append([w, n, s4(o[k]), s4(t.get(k)), ratio(t.get(k), o[k])])
    out += table(["workload", "N", "ocray s", "VTK s", "VTK / ocray"], body)
    out += ["", "*Perspective, the engine along `1,0.6,2`, fov 30, N = 5, classic (goals: perspective / orthographic ≤ 1.3, VTK / ocray ≥ 4)*", ""]
    body = []
    for sh in ["off", "on"]:
        p, q = o.get(("persp", "engine", f"perspective-{sh}")), o.get(("persp", "engine", f"orthographic-{sh}"))
        v = t.get(("persp", "engine", f"perspective-{sh}"))
        if p is not None:
            body.append([sh, s4(p), s4(q), DASH if q is None else f"{p / q:.2f}", s4(v), ratio(v, p)])
    out += table(["shading", "perspective s", "orthographic s", "perspective / orthographic", "VTK perspective s", "VTK / ocray"], body)
    out += ["", "*The engine along +z, N = 5, `--crop 0,127.3,0,255,0,127` (goal: cropped / whole ≤ 0.6)*", ""]
    body = []
    for c in ["classic", "ctf"]:
        a, b = o.get(("crop", "engine", f"cropped-{c}")), o.get(("crop", "engine", f"whole-{c}"))
        if a is not None:
            body.append([c, s4(a), s4(b), DASH if not b else f"{a / b:.2f}"])
    out += table(["correction", "cropped s", "whole s", "cropped / whole"], body)
    return out


def viewer(rows):
    by = {r["bench"]: r for r in rows}
    out = ["*The engine along `1,0.6,2`, CPU backend (goals: one client dragging ≥ 20 frames/s with round trips ≤ 50 ms "
           "median and ≤ 100 ms at the 99th percentile; eight clients dragging ≥ 3 frames/s each; a still ≤ 1.5 × "
           "`ocray render`'s render time plus its PNG encoding)*", ""]
    body = []
    for b, what in [("drag1", "1 client dragging, N = 1"), ("drag8", "8 clients dragging, N = 1"),
                    ("still", "1 client, stills at N = 5"), ("load16-ws", "load: 8 WebSocket clients dragging"),
                    ("load16-http", "load: 8 HTTP clients, stills N = 1")]:
        r = by.get(b)
        if r is None:
            continue
        pc = r["per_client"]
        fps = [c["fps"] for c in pc]
        errors = sum(len(c["errors"]) for c in pc)
        size = f"{med([c['mean_width'] for c in pc]):.0f} × {med([c['mean_height'] for c in pc]):.0f}"
        body.append([what, f"{min(fps):.1f} – {max(fps):.1f}", f"{med([c['rtt_median_ms'] for c in pc]):.1f}",
                     f"{max(c['rtt_p99_ms'] for c in pc):.1f}", size, errors])
    r = by.get("browser")
    if r is not None:
        body.append([f"headless Chromium dragging, N = 1 ({r.get('chromium', '')})", f"{r['fps']:.1f}",
                     f"{r['rtt_median_ms']:.1f}", f"{r['rtt_p99_ms']:.1f}",
                     f"{r['mean_width']:.0f} × {r['mean_height']:.0f}", len(r["errors"])])
    out += table(["clients", "frames/s (each)", "round trip median ms", "p99 ms", "frame px", "errors"], body)
    r = by.get("still")
    if r is not None:
        c = r["per_client"][0]
        base = r["render_seconds"] * 1e3 + c["encode_ms"]
        out += ["", f"Still: round trip {c['rtt_median_ms']:.1f} ms median against `ocray render`'s {r['render_seconds'] * 1e3:.1f} ms "
                f"render + {c['encode_ms']:.1f} ms PNG encoding = {base:.1f} ms: **{c['rtt_median_ms'] / base:.2f} ×** (goal ≤ 1.5)."]
    r = by.get("load16-ws")
    if r is not None and "server_hwm_kib" in r:
        out += ["", f"Load: the server's peak resident memory {r['server_hwm_kib'] / 1024:.0f} MiB (the engine is 8 MiB)."]
    return out


def clinical(rows):
    best, vtk, mem, index = {}, {}, {}, []
    for r in rows:
        if r.get("memory"):
            mem[r["variant"]] = r
        elif r["renderer"] == "ocray":
            best.setdefault((r["N"], r["variant"]), {}).setdefault(r["repeat"], []).append(r["seconds"])
            if r.get("index_seconds") is not None:
                index.append(r["index_seconds"])
        else:
            vtk.setdefault(r["N"], []).append(r["s_per_frame"])
    o = {k: med([min(v) for v in reps.values()]) for k, reps in best.items()}
    t = {k: med(v) for k, v in vtk.items()}
    out = ["*The CT head upsampled to 511×511×225 i16, a bone TF, +z, shading off (goal: VTK / ocray ≥ 10 for both "
           "corrections at N = 1 and 5)*", ""]
    body = []
    for n in [1, 5]:
        for c in ["classic", "ctf"]:
            if (n, c) in o:
                body.append([n, c, s4(o[(n, c)]), s4(t.get(n)), ratio(t.get(n), o[(n, c)])])
    out += table(["N", "correction", "ocray s", "VTK (classic) s", "VTK / ocray"], body)
    if index:
        out += ["", f"ocray's bricks (`index_seconds`: built once per volume after the load, outside `seconds`, as VTK "
                f"builds its min-max volume in an untimed first frame): median {med(index):.4f} s."]
    if mem:
        out += ["", "*Resident memory of one render, N = 5 (goal: ≤ volume + 10 % + 32 MiB)*", ""]
        body = []
        for c, r in sorted(mem.items()):
            vol = r["volume_bytes"] / 2**20
            rss = r["max_rss_kib"] / 1024
            body.append([c, f"{vol:.0f}", f"{rss:.0f}", f"{vol * 1.1 + 32:.0f}", "yes" if rss <= vol * 1.1 + 32 else "**no**"])
        out += table(["correction", "volume MiB", "max RSS MiB", "goal MiB", "met?"], body)
    return out


def lavapipe_vtk(rows):
    """ocray's Vulkan pipelines and VTK's GPU mapper per repeat; the median ratio over repeats."""
    by = {}
    for r in rows:
        run = "vtk" if r.get("renderer") == "vtk-gpu" else r.get("run")
        if run and "s_per_frame" in r:
            by.setdefault((r["workload"], r["N"], shading(r)), {}).setdefault(r["repeat"], {})[run] = r["s_per_frame"]
    out = []
    for k in sorted(by, key=lambda k: (wkey(k[0]), k[1], k[2])):
        reps = by[k].values()
        cells = [s4(med([v["vtk"] for v in reps if "vtk" in v]))]
        for run in ["fused", "slices"]:
            both = [v for v in reps if "vtk" in v and run in v]
            cells += [s4(med([v[run] for v in both])), f"{med([v['vtk'] / v[run] for v in both]):.1f}×" if both else DASH]
        out.append(list(k) + cells)
    return table(["workload", "N", "shading", "VTK GPU s", "fused s", "VTK / fused", "slices s", "VTK / slices"], out)


def ctf(rows):
    by = {}
    for r in rows:
        by.setdefault((r["workload"], r["N"], r["shading"]), {}).setdefault(r["repeat"], {})[r["correction"]] = r
    order = {"cthead": 0, "t2w": 1, "clinical": 2}
    body = []
    for k in sorted(by, key=lambda k: (order.get(k[0], 9), k[1], k[2])):
        reps = [v for v in by[k].values() if "classic" in v and "ctf" in v]
        if not reps:
            continue
        cb, fb = med([v["classic"]["batch_s"] for v in reps]), med([v["ctf"]["batch_s"] for v in reps])
        co, fo = med([v["classic"]["oneshot_s"] for v in reps]), med([v["ctf"]["oneshot_s"] for v in reps])
        rb = med([v["ctf"]["batch_s"] / v["classic"]["batch_s"] for v in reps])
        ro = med([v["ctf"]["oneshot_s"] / v["classic"]["oneshot_s"] for v in reps])
        body.append([k[0], k[1], k[2], s4(cb), s4(fb), f"{rb:.2f}" + ("" if rb <= 1.5 else " (**no**)"),
                     s4(co), s4(fo), f"{ro:.2f}"])
    return ["*CTF / classic within each repeat, median over repeats (goal: ≤ 1.5)*", ""] + table(
        ["workload", "N", "shading", "classic batch s", "CTF batch s", "CTF / classic (batch)", "classic one-shot s",
         "CTF one-shot s", "CTF / classic (one-shot)"], body)


# (name, title, renderer), in the order of the page; what each measures in WHAT.
BENCHMARKS = [
    ("versus", "ocray against VTK and VolPack, side by side", versus),
    ("axis", "Every axis-view configuration", axis),
    ("oblique", "Oblique views against VTK", oblique),
    ("views", "Perspective, crop and MIP against VTK", views),
    ("viewer", "The viewer (`ocray view`): frames and round trips", viewer),
    ("clinical", "A clinical-size CT against VTK", clinical),
    ("ctf", "CTF against classic on wide integer ranges", ctf),
    ("key", "The key comparison, interleaved repeats", key),
    ("peers", "The peers alone", peers),
    ("oneshot_cpu", "One image per process, warm frames and batch jobs (CPU)", oneshot),
    ("oneshot_vulkan", "One image per process, warm frames and batch jobs (Vulkan)", oneshot),
    ("memory", "Peak resident memory", memory),
    ("check", "Accuracy against the f64 reference", check),
    ("lavapipe", "Vulkan on lavapipe beside the CPU, axis views", lavapipe),
    ("lavapipe_oblique", "Vulkan on lavapipe beside the CPU, oblique view", lavapipe),
    ("lavapipe_vtk", "Vulkan on lavapipe against VTK's GPU mapper on llvmpipe", lavapipe_vtk),
    ("cluster_goal", "Cluster efficiency at P = 2", cluster_goal),
    ("cluster", "Cluster speed-up, every mode", cluster),
    ("paper", "The paper's Tables 1 and 2", paper),
    ("device_vulkan", "A real GPU: Vulkan fused and slices", gpu),
    ("device_cpu", "A real GPU's machine: the CPU backend", axis),
]

WHAT = {
    "versus": "`bench/versus.sh`. Classic correction, +z, all cores (VolPack: one). VTK fixed point: median of 5 frames; "
              "VolPack unshaded only (its harness does not shade); one-shot: median `seconds` of 5 fresh `ocray render "
              "--json` processes; warm: `ocray-bench`'s median frame. Ratios = peer ÷ ocray, within this one run.",
    "axis": "`bench/run.sh` (step `cpu`): `ocray-bench --workload all`, +z, ERT and skipping on, all cores. "
            "Cell: median s/frame and SPEC samples/s at that median; skipped = ray-cells skipped as empty (classic).",
    "oblique": "`bench/oblique.sh`: the view `1,0.6,2`, VTK fixed point with the same direction, image size and samples "
               "per ray, interleaved with ocray in repeats; medians over the repeats. Warm = `ocray-bench`, one-shot = "
               "`ocray render --json` in a fresh process; max diff on the central 64×64 rays.",
    "views": "`bench/views.sh`: ocray = the fastest of three fresh `ocray render --json` processes, the median over "
             "interleaved repeats; VTK fixed point (`vtk_peer.py --blend mip`, `--perspective 30`) its render-only "
             "median, same image size and samples per ray.",
    "viewer": "`bench/viewer.sh`: `ocray view` on the engine and the load generator `ocray-viewer-load` on the same "
              "machine; each client sends a state, waits for its frame and decodes it (one in flight), the view turning "
              "3° a state; frames/s over the run; round trip = state sent to image decoded.",
    "clinical": "`bench/clinical.sh`: the CT head upsampled linearly to 511×511×225 int16 minus 1024 "
                "(`bench/clinical_volume.py`), `bench/clinical_bone.json` over `--lo -1024 --hi 2248`; ocray = the fastest "
                "of three fresh `ocray render --json` processes, the median over interleaved repeats; VTK fixed point its "
                "render-only median (classic: it has no CTF).",
    "ctf": "`bench/ctf.sh`: the CT head (u16, `ct-bone`), the T2w MRI (i16, `mri-brain`) and `bench/clinical.sh`'s "
           "CT (i16, its bone TF), +z; batch = the median `seconds` of one `ocray batch` of identical jobs (its first "
           "apart), one-shot = the fastest of three fresh `ocray render --json` processes; classic and CTF in turn, "
           "in repeats.",
    "key": "`bench/run.sh` (step `key`): N = 5, classic, shading off, +z; ocray, VTK fixed point and VolPack "
           "interleaved; the median of the repeats' medians and their range.",
    "peers": "`bench/run.sh` (step `peers`): the four peers of `../shared/peers/run.sh` (classic, shading off, +z), "
             "one run each, median of 5 frames.",
    "oneshot_cpu": "`bench/oneshot.sh`: one-shot = `ocray render --json` in a fresh process (and the part before the "
                   "march); warm = `ocray-bench`; batch = jobs 2.. of one `ocray batch` of identical jobs (its first "
                   "job apart); medians pooled over interleaved repeats.",
    "oneshot_vulkan": "`BACKEND=vulkan bench/oneshot.sh`, as above, on the Vulkan backend.",
    "memory": "`bench/run.sh` (step `mem`): one process per workload rendering its 24 configurations once "
              "(`ocray-bench --peak-mem`): VmHWM against volume + image + 64 MiB, and `/usr/bin/time -v`'s maximum RSS.",
    "check": "`bench/run.sh` (step `check`): every configuration of `axis` against `ocray::reference::render_f64` on "
             "the central 64×64 rays, all four channels. SPEC 9 allows 1e-5 (2e-5 for ctf), plus 1e-4·max|C| with ERT.",
    "lavapipe": "`bench/lavapipe.sh`: `ocray-bench --backend vulkan`, fused and slices, with the exact tables "
                "(`--gpu-tables on`) and the paper's per-sample pipeline (`off`), beside the CPU backend in the same "
                "run; no validation layer. Lavapipe runs on the same cores: these say nothing about a GPU.",
    "lavapipe_oblique": "`bench/lavapipe.sh` (step `oblique`): the engine along `1,0.6,2`, classic, CPU, fused and slices.",
    "lavapipe_vtk": "`bench/lavapipe_vtk.sh`: ocray's Vulkan backend on lavapipe (`ocray-bench --backend vulkan`, "
                    "the exact tables, median frame) and VTK's `vtkOpenGLGPUVolumeRayCastMapper` on llvmpipe "
                    "(`vtk_peer.py --mapper gpu`, render-only median): the same LLVM software driver on the same cores; "
                    "interleaved in repeats, ratios VTK ÷ ocray within each repeat, median over repeats.",
    "cluster_goal": "`bench/cluster_goal.sh`: the engine, N = 5, shading on, each rank `--threads 1`; P = 1 and 2 "
                    "alternated in repeats, each the median of 7 warm frames (`render --repeat`); the fastest repeat, "
                    "and the median repeat's efficiency. Efficiency = T(1) / (W·T(2)), W the ranks that render "
                    "(1 for `dynamic`, whose master renders nothing).",
    "cluster": "`bench/cluster.sh`: three volumes, N = 5, each rank `--threads 1`, T = rank 0's frame (communication "
               "included), median of 7 warm frames of one `mpirun`. * = more ranks than cores (oversubscribed: the "
               "protocols working, not scaling).",
    "paper": "`bench/paper.sh`: Lee & Newman's Tables 1 and 2 with the nearest volumes here, shading off, +z, the median "
             "of 4 frames a cell in one `ocray batch` per volume. The full report (the per-sample GPU pipeline, the "
             "claims checked, Figures 5 and 7): `bench/paper/REPORT.md`.",
    "device_vulkan": "`bench/device.sh` on a machine with a GPU: `ocray-bench --backend vulkan`, fused and slices, "
                     "10 frames, every correction.",
    "device_cpu": "`bench/device.sh`: the CPU backend on that machine's cores, classic and CTF.",
}


def load():
    """{name: {isa: (machine, rows)}} from bench/results/NAME.ISA.jsonl."""
    out = {}
    for p in sorted(glob.glob(os.path.join(RESULTS, "*.jsonl"))):
        base = os.path.basename(p)[: -len(".jsonl")]
        if "." not in base:
            print(f"tables.py: {p}: not NAME.ISA.jsonl, left out", file=sys.stderr)
            continue
        name, isa = base.rsplit(".", 1)
        with open(p) as f:
            lines = [json.loads(l) for l in f if l.strip()]
        if not lines or "machine" not in lines[0]:
            print(f"tables.py: {p}: no machine record on its first line, left out", file=sys.stderr)
            continue
        out.setdefault(name, {})[isa] = (lines[0]["machine"], lines[1:])
    return out


def machine_line(isa, m):
    label = {"avx2": "AVX2", "avx2-forced": "AVX2", "avx512": "AVX-512"}.get(isa, isa)
    if m.get("isa_forced"):
        label += ", forced"
    cpu = m.get("cpu", "?") + (f" ({m['cpu_detail']})" if m.get("cpu_detail") else "")
    mem = f", {m['mem_gib']} GiB" if m.get("mem_gib") is not None else ""
    dirty = " (dirty)" if m.get("dirty") else ""
    extra = "".join(f", {k.replace('_', ' ')} {m[k]}" for k in ("gpu", "vulkan_device") if m.get(k))
    line = f"**{label}**: {cpu}, {m.get('cores', '?')} cores{mem}, {m.get('date', '?')}, git {m.get('git', '?')}{dirty}{extra}."
    if m.get("command"):
        line += f" Command: `{m['command']}`."
    notes = [m[k] for k in ("note", "isa_note") if m.get(k)]
    if notes:
        line += " Note: " + "; ".join(notes) + "."
    return line


def section(name, title, render, data):
    lines = [f"### {title} (`{name}`)", "", WHAT.get(name, ""), ""]
    files = data.get(name)
    if not files:
        return lines + ["No result file yet.", ""]
    for isa in sorted(files, key=lambda i: (ISA_ORDER.index(i) if i in ISA_ORDER else 9, i)):
        m, rows = files[isa]
        lines += [machine_line(isa, m), ""]
        lines += render(rows) if rows else ["No rows."]
        lines.append("")
        if name == "cluster" and os.path.exists(os.path.join(RESULTS, f"cluster.{isa}.png")):
            lines += [f"![cluster speed-up, {isa}](../bench/results/cluster.{isa}.png)", ""]
    return lines


def generate(data, names=None):
    known = {b[0] for b in BENCHMARKS}
    for name in sorted(set(data) - known):
        print(f"tables.py: no table for bench/results/{name}.*.jsonl", file=sys.stderr)
    lines = []
    for name, title, render in BENCHMARKS:
        if names is None or name in names:
            lines += section(name, title, render, data)
    return "\n".join(lines).rstrip("\n") + "\n"


def shown(path):
    """`path` from the repository root where it lies under it."""
    rel = os.path.relpath(os.path.abspath(path), ROOT)
    return path if rel.startswith("..") else rel


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/performance.md's tables are stale")
    ap.add_argument("--print", nargs="+", metavar="NAME", help="print these benchmarks' sections instead")
    ap.add_argument("--doc", default=DOC, help="the page to rewrite (default docs/performance.md)")
    a = ap.parse_args()
    data = load()
    if a.print:
        sys.stdout.write(generate(data, set(a.print)))
        return 0
    with open(a.doc) as f:
        doc = f.read()
    if doc.count(BEGIN) != 1 or doc.count(END) != 1 or doc.index(BEGIN) > doc.index(END):
        print(f"tables.py: {a.doc} needs one '{BEGIN}' line and one '{END}' line after it", file=sys.stderr)
        return 2
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = (head + BEGIN + "\n<!-- Written by python3 bench/tables.py from bench/results/*.jsonl: "
           "rerun it rather than edit here. -->\n\n" + generate(data) + "\n" + END + tail)
    if a.check:
        if new != doc:
            print(f"tables.py: {shown(a.doc)} is stale: run python3 bench/tables.py", file=sys.stderr)
            return 1
        return 0
    if new != doc:
        with open(a.doc, "w") as f:
            f.write(new)
        print(f"tables.py: rewrote the tables of {shown(a.doc)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
