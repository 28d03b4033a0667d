#!/usr/bin/env python3
"""The viewer's drag goal measured in a real browser (bench/viewer.sh, step `browser`).

Starts `ocray view` on the engine along 1,0.6,2 (N = 1, classic, the CPU
backend), opens the page in headless Chromium (Debian's, through
Playwright, as python/tests/test_viewer_browser.py does), drags on the
image in a circle at 60 mouse events a second for SECONDS (default 20),
releases, and prints one JSON line: the frames drawn while dragging per
second, the round trip (state sent to image drawn, from the page's own
`window.ocray.rtts`) median and 99th percentile, the frames' mean size,
and the still's round trip after the release.

    target/pyvenv/bin/python bench/viewer_browser.py [--seconds S] [--ocray BIN]
"""

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def pct(v, p):
    v = sorted(v)
    return v[round((len(v) - 1) * p)] if v else None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--ocray", default=str(ROOT / "target" / "release" / "ocray"))
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    ap.add_argument("--shared", default=os.environ.get("SHARED", str(ROOT.parent / "shared")))
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    shared = Path(a.shared)
    server = subprocess.Popen(
        [a.ocray, "view", str(shared / "data" / "engine_256x256x128_uint8.raw"), "--tf",
         str(shared / "peers" / "tfs" / "engine.json"), "--view-dir=1,0.6,2", "-N", "1", "--correction", "classic"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = server.stdout.readline().strip().split("ocray view: ", 1)[1]
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=a.chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.goto(url)
            page.wait_for_function("() => window.ocray && window.ocray.ready", timeout=60000)
            box = page.locator("#view").bounding_box()
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            r = min(box["width"], box["height"]) / 4
            page.mouse.move(cx + r, cy)
            page.mouse.down()
            t0 = time.monotonic()
            k = 0
            while time.monotonic() - t0 < a.seconds:
                k += 1
                ang = k * 2 * math.pi / 120
                page.mouse.move(cx + r * math.cos(ang), cy + r * math.sin(ang))
                time.sleep(max(0.0, t0 + k / 60 - time.monotonic()))
            page.mouse.up()
            t_up = time.monotonic()
            page.wait_for_function("() => window.ocray.lastStill && window.ocray.lastStill.blob", timeout=60000)
            page.wait_for_timeout(500)
            rtts = page.evaluate("() => window.ocray.rtts")
            browser.close()
        drag = [x for x in rtts if x["dragging"]]
        drag_ms = [x["ms"] for x in drag]
        span = (drag[-1]["t"] - drag[0]["t"]) / 1000 if len(drag) > 1 else float("nan")
        stills = [x["ms"] for x in rtts if not x["dragging"]]
        print(json.dumps({
            "bench": "browser", "seconds": a.seconds, "mouse_events": k,
            "frames_dragging": len(drag), "fps": (len(drag) - 1) / span if len(drag) > 1 else 0,
            "rtt_median_ms": pct(drag_ms, 0.5), "rtt_p99_ms": pct(drag_ms, 0.99),
            "mean_width": sum(x["width"] for x in drag) / max(1, len(drag)),
            "mean_height": sum(x["height"] for x in drag) / max(1, len(drag)),
            "still_rtt_ms": stills[-1] if stills else None, "errors": errors,
            "chromium": subprocess.run([a.chromium, "--version"], capture_output=True, text=True).stdout.strip(),
        }))
        return 0 if not errors else 1
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(timeout=20)


if __name__ == "__main__":
    sys.exit(main())
