"""Summarises bench/results/oblique.jsonl (bench/oblique.sh) as a markdown table."""
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
head = rows[0]
vtk, warm, one, chk = {}, {}, {}, {}
for r in rows[1:]:
    if r.get("check"):
        chk[(r["workload"], r["N"], r["correction"], r["shading"])] = r.get("check_max_abs")
    elif r.get("renderer") == "vtk-fixedpoint":
        vtk.setdefault((r["workload"], r["N"], r["shading"]), []).append(r["s_per_frame"])
    elif r.get("renderer") == "ocray-oneshot":
        one.setdefault((r["workload"], r["N"], r["correction"], "on" if r["shading"] else "off"), []).append(r["seconds"])
    elif "s_per_frame" in r:
        warm.setdefault((r["workload"], r["N"], r["correction"], r["shading"]), []).append(r["s_per_frame"])
print(f"Oblique view `{head['dir']}`, {head['machine']}, git {head['git']}, load at start {head['loadavg']}.")
print("Medians over the interleaved rounds; VTK fixed point with the same direction, image size and samples per ray.\n")
print("| workload | N | shading | VTK s | ocray classic warm s | one-shot s | × VTK | ocray ctf warm s | one-shot s | × VTK | max diff vs f64 (classic / ctf) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
med = lambda v: statistics.median(v) if v else float("nan")
for w in ["engine", "mni"]:
    for n in [1, 5]:
        for sh in ["off", "on"]:
            t = med(vtk.get((w, n, sh), []))
            cells = []
            for c in ["classic", "ctf"]:
                a = med(warm.get((w, n, c, sh), []))
                o = med(one.get((w, n, c, sh), []))
                cells += [f"{a:.4f}", f"{o:.4f}", f"{t / a:.1f}×"]
            d = [chk.get((w, n, c, sh)) for c in ["classic", "ctf"]]
            ds = " / ".join("?" if x is None else f"{x:.1e}" for x in d)
            print(f"| {w} | {n} | {sh} | {t:.4f} | " + " | ".join(cells) + f" | {ds} |")
