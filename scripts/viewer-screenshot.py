#!/usr/bin/env python3
"""Takes docs/viewer.png: the `ocray view` page in headless Chromium.

Usage (from anywhere; not run in CI):

    cargo build --release
    scripts/python-tests.sh            # once: makes target/pyvenv with playwright
    target/pyvenv/bin/python scripts/viewer-screenshot.py [--out docs/viewer.png]

It starts `target/release/ocray view` on the engine
(../shared/data/engine_256x256x128_uint8.raw with
../shared/peers/tfs/engine.json, along 1,0.6,2), opens the page in Debian's
Chromium (/usr/bin/chromium, scripts/setup.sh installs it) at 1280 x 800,
waits for the first full-quality still, opens the "Copy command" box and
writes the screenshot. The server is stopped with SIGTERM at the end.
"""

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "docs" / "viewer.png"), help="the PNG to write (default docs/viewer.png)")
    ap.add_argument("--ocray", default=str(ROOT / "target" / "release" / "ocray"), help="the ocray binary")
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium", help="the Chromium binary")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=800)
    a = ap.parse_args()

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        venv = ROOT / "target" / "pyvenv" / "bin" / "python"
        if venv.exists() and Path(sys.executable) != venv:
            os.execv(str(venv), [str(venv), __file__, *sys.argv[1:]])
        sys.exit("viewer-screenshot: no playwright: run scripts/python-tests.sh once (it makes target/pyvenv)")

    for path, what in ((a.ocray, "run `cargo build --release`"), (a.chromium, "install Debian's chromium (scripts/setup.sh)")):
        if not Path(path).exists():
            sys.exit(f"viewer-screenshot: {path} missing: {what}")

    proc = subprocess.Popen(
        [a.ocray, "view", "../shared/data/engine_256x256x128_uint8.raw", "--tf", "../shared/peers/tfs/engine.json",
         "--view-dir=1,0.6,2", "-N", "4", "--size=500,540", "--pixel-spacing=0.62", "--port", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, text=True,
    )
    try:
        line = proc.stdout.readline().strip()
        m = re.match(r"ocray view: (http://\S+)$", line)
        if not m:
            sys.exit(f"viewer-screenshot: `ocray view` printed {line!r}")
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=a.chromium, args=["--no-sandbox", "--disable-dev-shm-usage"])
            page = b.new_page(viewport={"width": a.width, "height": a.height})
            errors = []
            page.on("console", lambda msg: msg.type == "error" and errors.append(msg.text))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(m.group(1))
            page.wait_for_function("() => window.ocray && ocray.ready", timeout=60_000)
            page.click("#copy-command")
            page.mouse.click(a.width - 20, 20)  # no focus ring on a button
            page.wait_for_timeout(300)
            Path(a.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=a.out)
            b.close()
        if errors:
            print("viewer-screenshot: the page said:", *errors, sep="\n  ", file=sys.stderr)
        print(f"wrote {a.out}")
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=15)


if __name__ == "__main__":
    main()
