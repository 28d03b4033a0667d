"""`ocray view` in a real browser: the page (src/view/page.html) opened in
headless Chromium (Debian's, /usr/bin/chromium, driven by Playwright),
dragged with the mouse, and its still compared bit for bit with the PNG
`ocray render` writes for the command line the page shows."""

import base64
import json
import os
import re
import selectors
import shlex
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "target" / "release" / "ocray"
ENGINE = "../shared/data/engine_256x256x128_uint8.raw"
ENGINE_TF = "../shared/peers/tfs/engine.json"
CHROMIUM = os.environ.get("OCRAY_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"

pytestmark = pytest.mark.skipif(
    not Path(CHROMIUM).exists(),
    reason=f"no Chromium at {CHROMIUM}: scripts/setup.sh installs Debian's `chromium`",
)

# How long the page may take for one still (the engine at 285 x 306 takes
# about 0.1 s on the CPU; a loaded CI box is slower).
STILL_MS = 30_000


def start_view(*args):
    """Starts `ocray view ARGS` from the repository root; returns the
    process and the URL it prints."""
    assert CLI.exists(), f"{CLI} missing: run `cargo build --release` first"
    proc = subprocess.Popen(
        [str(CLI), "view", *args, "--port", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + 30
    line = ""
    while time.monotonic() < deadline and not line:
        if sel.select(timeout=0.5):
            line = proc.stdout.readline()
            if not line:
                break
        elif proc.poll() is not None:
            break
    sel.close()
    m = re.match(r"ocray view: (http://\S+/\?token=\S+)$", line.strip())
    if not m:
        proc.kill()
        _, err = proc.communicate(timeout=10)
        raise AssertionError(f"`ocray view` printed {line!r}, not its URL; stderr: {err.strip()}")
    return proc, m.group(1)


def stop_view(proc):
    """SIGTERM: the server ends with 143."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise AssertionError("`ocray view` did not end within 15 s of SIGTERM")
    err = proc.stderr.read()
    assert proc.returncode == 143, f"`ocray view` ended with {proc.returncode} after SIGTERM; stderr: {err.strip()}"


@pytest.fixture(scope="module")
def server():
    proc, url = start_view(ENGINE, "--tf", ENGINE_TF, "--view-dir=1,0.6,2")
    try:
        yield url
    finally:
        stop_view(proc)


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        # Debian's Chromium, never a downloaded one; as root it needs
        # --no-sandbox, and containers have a small /dev/shm.
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-dev-shm-usage"])
        try:
            yield b
        finally:
            b.close()


class Page:
    """The page and what its console said."""

    def __init__(self, page):
        self.page = page
        self.errors = []
        page.on("console", lambda m: m.type == "error" and self.errors.append(f"console: {m.text}"))
        page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))

    def js(self, expr, arg=None):
        return self.page.evaluate(expr, arg)

    def wait_still(self):
        """Waits for the still of the last state sent; returns its PNG bytes."""
        self.page.wait_for_function(
            "() => ocray.lastStill && ocray.lastStill.id === ocray.sentId", timeout=STILL_MS)
        return self.still_bytes("ocray.lastStill")

    def still_bytes(self, expr):
        b64 = self.js(f"""async () => {{
            const a = new Uint8Array(await ({expr}).blob.arrayBuffer());
            let s = '';
            for (let i = 0; i < a.length; i += 0x8000) s += String.fromCharCode(...a.subarray(i, i + 0x8000));
            return btoa(s);
        }}""")
        return base64.b64decode(b64)

    def assert_clean(self):
        assert self.errors == [], self.errors
        assert self.js("ocray.error") == "", self.js("ocray.error")


@pytest.fixture(scope="module")
def page(server, browser):
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    pg = Page(ctx.new_page())
    pg.page.goto(server)
    pg.page.wait_for_function("() => window.ocray && ocray.ready", timeout=STILL_MS)
    try:
        yield pg
    finally:
        ctx.close()


def render_command(pg, tmp_path):
    """Runs the page's "Copy command" line with `ocray render` (the output
    and, for an inline TF, the page's ocray-tf.json put in tmp_path);
    returns the PNG's bytes."""
    pg.page.click("#copy-command")
    command = pg.js("ocray.command")
    assert pg.page.input_value("#command") == command
    argv = shlex.split(command)
    assert argv[:2] == ["ocray", "render"], command
    argv[0] = str(CLI)
    out = tmp_path / "cli.png"
    i = argv.index("--output")
    argv[i + 1] = str(out)
    if "--tf" in argv:
        # The page's download link: the SPEC JSON of POST api/tf.
        link = pg.page.locator("#tf-download")
        link.wait_for(state="visible")
        pg.page.wait_for_function("() => document.getElementById('tf-download').href.startsWith('blob:') && ocray.tfFile")
        text = pg.js("ocray.tfFile")
        assert "points" in json.loads(text)
        tf = tmp_path / "ocray-tf.json"
        tf.write_text(text)
        argv[argv.index("--tf") + 1] = str(tf)
    p = subprocess.run([*argv, "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"{command}: {p.stderr}"
    return out.read_bytes()


def render_manifest(pg, tmp_path):
    """Runs the page's batch manifest (the volume made absolute, the TF
    file and the output in tmp_path) with `ocray batch`; returns the PNG."""
    manifest = json.loads(pg.page.input_value("#manifest"))
    assert manifest == pg.js("ocray.manifest")
    (job,) = manifest["jobs"]
    assert job["output"] == "ocray.png"
    job["volume"] = str((ROOT / job["volume"]).resolve())
    if "tf" in job:
        assert job["tf"] == "ocray-tf.json"
        assert (tmp_path / "ocray-tf.json").exists()
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(manifest))
    (tmp_path / "ocray.png").unlink(missing_ok=True)
    p = subprocess.run([str(CLI), "batch", str(path), "--quiet"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"{manifest}: {p.stdout} {p.stderr}"
    return (tmp_path / "ocray.png").read_bytes()


def drag(pg, dx, dy, steps=8):
    """A left-button drag across the middle of the image, with pauses so
    that frames come back while it moves."""
    box = pg.page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    m = pg.page.mouse
    m.move(x, y)
    m.down()
    for i in range(1, steps + 1):
        m.move(x + dx * i / steps, y + dy * i / steps)
        pg.page.wait_for_timeout(80)
    m.up()


def test_drag_and_still_is_ocray_render(page, tmp_path):
    first = page.wait_still()
    assert first[:8] == b"\x89PNG\r\n\x1a\n"
    state0 = page.js("ocray.state")
    assert state0["view-dir"] in ([1, 0.6, 2], "1,0.6,2"), state0
    frames0 = page.js("ocray.frames")
    sent0 = page.js("ocray.sentId")

    drag(page, 120, 40)
    still = page.wait_still()

    log = [f for f in page.js("ocray.log") if f["id"] > sent0]
    moving = [f for f in log if f["dragging"]]
    assert page.js("ocray.frames") > frames0 + 1, log
    assert len(moving) >= 2, f"frames while dragging: {log}"
    assert len({f["hash"] for f in moving}) >= 2, f"the image did not change while dragging: {log}"
    state = page.js("ocray.state")
    assert state != state0
    assert "view-dir" in state and "up" in state, state
    assert page.js("ocray.lastStill.state") == state
    assert still != first

    # Bit for bit what `ocray render` writes for the page's command line,
    # and what `ocray batch` writes for its manifest.
    assert render_command(page, tmp_path) == still
    assert render_manifest(page, tmp_path) == still
    page.assert_clean()


def test_correction_changes_image(page, tmp_path):
    before = page.wait_still()
    assert page.page.input_value("#correction") == "ctf"
    page.page.select_option("#correction", "none")
    after = page.wait_still()
    assert page.js("ocray.lastStill.state")["correction"] == "none"
    assert after != before
    assert render_command(page, tmp_path) == after
    page.assert_clean()


def test_server_error_is_shown(page):
    page.wait_still()
    page.js("ocray.patch({'N': 1000})")
    page.page.wait_for_function("() => ocray.error !== ''", timeout=STILL_MS)
    assert "N" in page.js("ocray.error") and page.page.locator("#message").is_visible()
    page.js("ocray.patch({'N': 1})")
    page.wait_still()
    assert page.js("ocray.error") == ""
    page.assert_clean()


def test_side_by_side(page):
    # At N = 1 classic and ctf may agree; at N = 4 the three differ.
    page.page.fill("#N", "4")
    page.page.dispatch_event("#N", "change")
    page.wait_still()
    assert page.js("ocray.state")["N"] == 4
    page.page.check("#side-by-side")
    page.page.wait_for_function(
        "() => ocray.panels.length === 3 && ocray.panels.every(p => p.lastStill && p.lastStill.id === ocray.sentId)",
        timeout=STILL_MS)
    stills = [page.still_bytes(f"ocray.panels[{i}].lastStill") for i in range(3)]
    corrections = page.js("ocray.panels.map(p => p.lastStill.state.correction)")
    assert corrections == ["none", "classic", "ctf"]
    assert len(set(stills)) == 3
    page.page.uncheck("#side-by-side")
    page.wait_still()
    page.assert_clean()
