"""ocray.view: the viewer's server in a background thread of this process."""

import json
import os
import subprocess
import tempfile
import urllib.error
import urllib.request

import numpy as np
import pytest

import ocray

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
ENGINE = os.path.join(ROOT, "..", "shared", "data", "engine_256x256x128_uint8.raw")
CLI = os.path.join(ROOT, "target", "release", "ocray")


def _call(viewer, path, body=None, token=True):
    base = viewer.url.split("?")[0]
    req = urllib.request.Request(base + path, data=None if body is None else json.dumps(body).encode())
    if token:
        req.add_header("Authorization", "Bearer " + viewer.url.split("?token=")[1])
    with urllib.request.urlopen(req, timeout=60) as r:
        return r.status, dict(r.headers), r.read()


def test_view_serves_what_ocray_render_writes():
    with ocray.view(ENGINE, tf_preset="engine", view_dir=(1, 0.6, 2)) as v:
        assert v.url.startswith("http://127.0.0.1:") and "?token=" in v.url
        assert "<iframe" in v._repr_html_() and v.url in v._repr_html_()
        status, _, body = _call(v, "api/volumes")
        info = json.loads(body)
        assert status == 200 and info["volumes"][0]["dims"] == [256, 256, 128]
        assert info["start"]["view-dir"] == [1, 0.6, 2]
        status, headers, png = _call(v, "api/render", {"tf-preset": "engine", "view-dir": [1, 0.6, 2], "N": 2})
        assert status == 200 and png.startswith(b"\x89PNG")
        assert "render;dur=" in headers["server-timing"]
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "a.png")
            subprocess.run([CLI, "render", ENGINE, "--tf-preset", "engine", "--view-dir=1,0.6,2", "-N", "2",
                            "-o", out], check=True, capture_output=True)
            with open(out, "rb") as f:
                assert f.read() == png
        with pytest.raises(urllib.error.HTTPError) as e:
            _call(v, "api/volumes", token=False)
        assert e.value.code == 401
    with pytest.raises(urllib.error.URLError):
        _call(v, "api/volumes")


def test_view_takes_arrays_and_a_proxy_base_url():
    a = (np.arange(16 * 16 * 16) % 251).astype(np.uint8).reshape(16, 16, 16)
    v = ocray.view(a, tf=[[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]], base_url="/proxy/{port}/",
                   allow_origin="https://hub.example.org")
    try:
        assert v.url.startswith(f"/proxy/{v.port}/?token=")
        native = v._native.url.split("?")[0]
        token = v.url.split("?token=")[1]
        req = urllib.request.Request(native + "api/render", data=b"{}",
                                     headers={"Authorization": "Bearer " + token, "Host": "hub.example.org"})
        with urllib.request.urlopen(req, timeout=60) as r:
            assert r.read().startswith(b"\x89PNG")
    finally:
        v.stop()
    v.stop()


def test_view_refuses_bad_starting_views():
    with pytest.raises(ocray.InputError, match="view-dir"):
        ocray.view(ENGINE, view_dir=(1, 2))
    with pytest.raises(ocray.InputError):
        ocray.view()
