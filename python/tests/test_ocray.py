"""The Python module against the CLI: the same voxels, the same images bit
for bit (CPU and, where a Vulkan device is usable, Vulkan), the same error
messages."""

import gzip
import json
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import ocray

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "target" / "release" / "ocray"
DATA = ROOT.parent / "shared" / "data"
ENGINE = DATA / "engine_256x256x128_uint8.raw"


def cli(*args):
    """Runs the CLI; returns the completed process."""
    assert CLI.exists(), f"{CLI} missing: run `cargo build --release` first"
    return subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True)


def cli_image(tmp_path, *args):
    """`ocray render ARGS -o out.npy`, read back."""
    out = tmp_path / "cli.npy"
    p = cli("render", *args, "-o", out)
    assert p.returncode == 0, p.stderr
    return np.load(out)


def cli_error(*args):
    """The message of a failing `ocray render ARGS` (after `ocray: error: `)."""
    p = cli("render", *args, "-o", "/tmp/ocray-py-never-written.npy")
    assert p.returncode == 2, p.stderr
    line = p.stderr.strip().splitlines()[-1]
    prefix = "ocray: error: "
    assert line.startswith(prefix), line
    return line[len(prefix):]


def vulkan_usable():
    p = cli("devices", "--json")
    return p.returncode == 0 and any(d["usable"] for d in json.loads(p.stdout)["devices"])


BACKENDS = ["cpu", pytest.param("vulkan", marks=pytest.mark.skipif(
    not vulkan_usable(), reason="no usable Vulkan device"))]


@pytest.fixture(scope="module")
def engine_crop(tmp_path_factory):
    """A 96x80x48 crop of the engine as a raw file the CLI reads by name,
    and its voxels [z, y, x]."""
    full = np.fromfile(ENGINE, dtype=np.uint8).reshape(128, 256, 256)
    crop = np.ascontiguousarray(full[40:88, 60:140, 80:176])
    path = tmp_path_factory.mktemp("vol") / "engine_96x80x48_uint8.raw"
    crop.tofile(path)
    return path, crop


# (Python keywords, the same as CLI options): axis and oblique views.
CASES = {
    "default-tf": ({}, []),  # the CLI's default for a volume file (auto)
    "axis": ({"tf_preset": "engine", "N": 3, "view": "-x"},
             ["--tf-preset", "engine", "-N", "3", "--view=-x"]),
    "axis-options": ({"tf_preset": "engine", "correction": "classic", "shading": False,
                      "background": (0.1, 0.2, 0.3), "lo": 20, "hi": 200, "view": "+y"},
                     ["--tf-preset", "engine", "--correction", "classic", "--shading", "off",
                      "--background", "0.1,0.2,0.3", "--lo", "20", "--hi", "200", "--view", "+y"]),
    "oblique-dir": ({"tf_preset": "engine", "N": 2, "view_dir": (1, 0.6, 2)},
                    ["--tf-preset", "engine", "-N", "2", "--view-dir", "1,0.6,2"]),
    "oblique-angles": ({"tf_preset": "engine", "azimuth": 30, "elevation": -20, "up": (0, 0, 1),
                        "size": (70, 60), "pixel_spacing": 1.5, "opacity_unit_distance": 2},
                       ["--tf-preset", "engine", "--azimuth", "30", "--elevation=-20",
                        "--up", "0,0,1", "--size", "70,60", "--pixel-spacing", "1.5",
                        "--opacity-unit-distance", "2"]),
    "perspective": ({"tf_preset": "engine", "N": 2, "projection": "perspective", "fov": 40,
                     "view_dir": (1, 0.6, 2)},
                    ["--tf-preset", "engine", "-N", "2", "--projection", "perspective", "--fov", "40",
                     "--view-dir", "1,0.6,2"]),
    "eye-cut-mip": ({"tf_preset": "engine", "N": 3, "projection": "perspective", "eye": (150, -40, 30),
                     "look_at": (48, 40, 24), "crop": (5, 90.5, 0, 70, 3, 40),
                     "clip": [(48, 40, 24, 1, 0.2, 0)], "blend": "mip"},
                    ["--tf-preset", "engine", "-N", "3", "--projection", "perspective",
                     "--eye", "150,-40,30", "--look-at", "48,40,24", "--crop", "5,90.5,0,70,3,40",
                     "--clip", "48,40,24,1,0.2,0", "--blend", "mip"]),
    "slab-average": ({"tf_preset": "engine", "slab": 12, "blend": "average", "view": "+x"},
                     ["--tf-preset", "engine", "--slab", "12", "--blend", "average", "--view", "+x"]),
}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", CASES)
def test_file_volume_matches_cli(tmp_path, engine_crop, backend, case):
    path, _ = engine_crop
    kwargs, args = CASES[case]
    got = ocray.render(ocray.load(path), backend=backend, **kwargs)
    want = cli_image(tmp_path, path, *args, "--backend", backend)
    assert got.dtype == np.float32 and got.shape == want.shape
    assert np.array_equal(got, want)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", ["axis", "oblique-dir"])
def test_numpy_array_matches_cli(tmp_path, backend, case):
    # A smooth float field, anisotropic spacing: the array's own path.
    z, y, x = np.mgrid[0:24, 0:30, 0:36].astype(np.float32)
    arr = np.sin(x / 5) * np.cos(y / 7) + z / 24
    path = tmp_path / "field_36x30x24_float32.raw"
    arr.astype("<f4").tofile(path)
    kwargs, args = CASES[case]
    kwargs = {**kwargs, "tf_preset": "grey-ramp"}
    args = [a if a != "engine" else "grey-ramp" for a in args]
    got = ocray.render(arr, spacing=(1, 1.5, 2), backend=backend, **kwargs)
    want = cli_image(tmp_path, path, "--spacing", 1, 1.5, 2, *args, "--backend", backend)
    assert np.array_equal(got, want)
    # Another memory layout, the same array: the same image.
    assert np.array_equal(ocray.render(np.asfortranarray(arr), spacing=(1, 1.5, 2), backend=backend,
                                       **kwargs), want)


def test_tf_file_and_points_match_cli(tmp_path, engine_crop):
    path, crop = engine_crop
    points = [[0.0, 0, 0, 0, 0], [0.3, 1, 0.5, 0, 0.1], [1.0, 1, 1, 1, 0.8]]
    tf = tmp_path / "tf.json"
    tf.write_text(json.dumps({"points": points}))
    want = cli_image(tmp_path, path, "--tf", tf, "-N", "2")
    assert np.array_equal(ocray.render(crop, tf=tf, N=2), want)
    assert np.array_equal(ocray.render(crop, tf=str(tf), N=2), want)
    assert np.array_equal(ocray.render(crop, tf=points, N=2), want)


def test_load_gives_the_raw_voxels():
    vol = ocray.load(ENGINE)
    want = np.fromfile(ENGINE, dtype=np.uint8).reshape(128, 256, 256)
    arr = vol.array
    assert arr.dtype == np.uint8 and arr.flags.c_contiguous
    assert np.array_equal(arr, want)
    assert vol.dims == (256, 256, 128)
    assert vol.spacing == (1.0, 1.0, 1.0)
    assert vol.dtype == "uint8" and vol.transform is None and vol.scaling is None
    assert vol.value_range == (float(want.min()), float(want.max()))


def test_load_options_as_the_cli(tmp_path):
    rng = np.random.default_rng(1)
    arr = rng.integers(-3000, 3000, size=(5, 6, 7), dtype=np.int16)
    path = tmp_path / "vol.bin"
    path.write_bytes(b"\0" * 16 + arr.astype(">i2").tobytes())
    vol = ocray.load(path, dims=(7, 6, 5), dtype="i16", endian="big", header=16,
                     spacing=(0.5, 1, 2))
    assert vol.array.dtype == np.int16 and np.array_equal(vol.array, arr)
    assert vol.spacing == (0.5, 1.0, 2.0) and vol.dims == (7, 6, 5)


def test_load_nifti_transform():
    path = DATA / "CT_AVM.nii.gz"
    vol = ocray.load(path)
    header = gzip.open(path).read(348)
    srow = np.array(struct.unpack("<12f", header[280:328]), dtype=np.float64).reshape(3, 4)
    assert vol.dims == struct.unpack("<3h", header[42:48])
    assert vol.scaling is not None
    # The transform where the loader states one: the file's sform (sform_code 1).
    if vol.transform is not None:
        assert vol.transform.shape == (4, 4) and vol.transform.dtype == np.float64
        assert np.allclose(vol.transform[:3], srow) and list(vol.transform[3]) == [0, 0, 0, 1]


def test_volume_from_array():
    arr = np.arange(2 * 3 * 4, dtype=np.uint16).reshape(2, 3, 4)
    vol = ocray.Volume(arr, spacing=(1, 2, 3))
    assert vol.dims == (4, 3, 2) and vol.spacing == (1.0, 2.0, 3.0) and vol.dtype == "uint16"
    assert np.array_equal(vol.array, arr)
    with pytest.raises(ocray.InputError, match="unsupported dtype float64"):
        ocray.Volume(arr.astype(np.float64))
    with pytest.raises(ocray.InputError, match="3-D"):
        ocray.Volume(arr[0])
    with pytest.raises(ocray.InputError, match="float volumes must be finite"):
        ocray.Volume(np.full((2, 2, 2), np.nan, dtype=np.float32))


@pytest.mark.parametrize("backend", BACKENDS)
def test_renderer_keeps_its_backend(engine_crop, backend):
    path, crop = engine_crop
    vol = ocray.load(path)
    r = ocray.Renderer(backend)
    assert r.backend == backend
    first = r.render(vol, tf_preset="engine", view_dir=(1, 0.6, 2))
    other = r.render(crop[:, :, :50], tf_preset="engine")
    again = r.render(vol, tf_preset="engine", view_dir=(1, 0.6, 2))
    assert np.array_equal(first, again)
    assert np.array_equal(first, ocray.render(vol, backend=backend, tf_preset="engine",
                                              view_dir=(1, 0.6, 2)))
    assert other.shape == (80, 50, 4)


@pytest.mark.parametrize("kwargs,args", [
    ({"view": "diagonal"}, ["--view", "diagonal"]),
    ({"view": "+x", "view_dir": (1, 0, 0)}, ["--view", "+x", "--view-dir", "1,0,0"]),
    ({"view_dir": (0, 0, 0)}, ["--view-dir", "0,0,0"]),
    ({"elevation": 90}, ["--elevation", "90"]),
    ({"tf_preset": "rainbow"}, ["--tf-preset", "rainbow"]),
    ({"correction": "cubic"}, ["--correction", "cubic"]),
    ({"N": 0}, ["-N", "0"]),
    ({"threads": 0}, ["--threads", "0"]),
    ({"background": (0, 0, 2)}, ["--background", "0,0,2"]),
    ({"pixel_spacing": -1}, ["--pixel-spacing=-1"]),
    ({"eye": (1, 2, 3)}, ["--eye", "1,2,3"]),
    ({"projection": "perspective", "look_at": (1, 2, 3)}, ["--projection", "perspective", "--look-at", "1,2,3"]),
    ({"projection": "perspective", "fov": 170}, ["--projection", "perspective", "--fov", "170"]),
    ({"projection": "fisheye"}, ["--projection", "fisheye"]),
    ({"crop": (3, 2, 0, 1, 0, 1)}, ["--crop", "3,2,0,1,0,1"]),
    ({"clip": [(0, 0, 0, 0, 0, 0)]}, ["--clip", "0,0,0,0,0,0"]),
    ({"blend": "max"}, ["--blend", "max"]),
    ({"crop_ras": (0, 1, 0, 1, 0, 1), "clip": [(0, 0, 0, 1, 0, 0)]},
     ["--crop-ras", "0,1,0,1,0,1", "--clip", "0,0,0,1,0,0"]),
])
def test_bad_options_raise_the_cli_message(engine_crop, kwargs, args):
    path, crop = engine_crop
    with pytest.raises(ocray.InputError) as e:
        ocray.render(crop, **kwargs)
    assert isinstance(e.value, ValueError)
    assert str(e.value) == cli_error(path, *args)


def test_bad_files_raise_the_cli_message(tmp_path, engine_crop):
    path, crop = engine_crop
    missing = tmp_path / "nothing_8x8x8_uint8.raw"
    with pytest.raises(ocray.FileError) as e:
        ocray.load(missing)
    assert isinstance(e.value, OSError) and str(e.value) == cli_error(missing)
    short = tmp_path / "short_8x8x8_uint8.raw"
    short.write_bytes(b"\0" * 100)
    with pytest.raises(OSError) as e:
        ocray.load(short)
    assert str(e.value) == cli_error(short)
    with pytest.raises(ocray.InputError) as e:
        ocray.load(path, dtype="u12")
    assert str(e.value) == cli_error(path, "--dtype", "u12")
    nii = DATA / "CT_AVM.nii.gz"
    with pytest.raises(ocray.InputError) as e:
        ocray.load(nii, dims=(1, 2, 3))
    assert str(e.value) == cli_error(nii, "--dims", 1, 2, 3)


def test_bad_tf_raises_the_cli_message(tmp_path, engine_crop):
    path, crop = engine_crop
    bad = tmp_path / "bad.json"
    bad.write_text('{"points": [[0.5, 0, 0, 0, 0], [0.2, 1, 1, 1, 1]]}')
    with pytest.raises(ocray.InputError) as e:
        ocray.render(crop, tf=bad)
    assert str(e.value) == cli_error(path, "--tf", bad)
    missing = tmp_path / "missing.json"
    with pytest.raises(ocray.FileError) as e:
        ocray.render(crop, tf=missing)
    assert str(e.value) == cli_error(path, "--tf", missing)
    with pytest.raises(ocray.InputError):
        ocray.render(crop, tf=bad, tf_preset="engine")


def test_bad_backend_raises_the_cli_message(engine_crop):
    path, _ = engine_crop
    with pytest.raises(ocray.InputError) as e:
        ocray.Renderer("opengl")
    assert str(e.value) == cli_error(path, "--backend", "opengl")
    with pytest.raises(ocray.InputError) as e:
        ocray.Renderer("vulkan", gpu_mode="turbo")
    assert str(e.value) == cli_error(path, "--backend", "vulkan", "--gpu-mode", "turbo")


def test_presets_listed():
    p = cli("presets", "--json")
    assert p.returncode == 0, p.stderr
    want = [d["name"] for d in json.loads(p.stdout)["presets"]]
    assert [n for n, _ in ocray.presets()] == want and "engine" in want


def test_tf_warnings_as_the_cli(tmp_path, engine_crop):
    path, crop = engine_crop
    # A ParaView map with a midpoint other than 0.5: read as linear, with a warning.
    tf = tmp_path / "pv.json"
    tf.write_text(json.dumps([{"Name": "m", "RGBPoints": [0, 0, 0, 0, 255, 1, 1, 1],
                               "Points": [0, 0, 0.3, 0, 255, 1, 0.5, 0]}]))
    out = tmp_path / "cli.npy"
    p = cli("render", path, "--tf", tf, "-o", out)
    assert p.returncode == 0, p.stderr
    cli_warnings = [line[len("ocray: warning: "):] for line in p.stderr.splitlines()
                    if line.startswith("ocray: warning: ")]
    assert cli_warnings
    with pytest.warns(ocray.RenderWarning) as record:
        img = ocray.render(crop, tf=tf)
    assert [str(w.message) for w in record] == cli_warnings
    assert np.array_equal(img, np.load(out))


def test_renderer_shared_by_threads(engine_crop):
    # The GIL is released while rendering; the backend is locked per render.
    from concurrent.futures import ThreadPoolExecutor
    path, crop = engine_crop
    vol = ocray.Volume(crop)
    r = ocray.Renderer("cpu", threads=1)
    views = ["+z", "-x", "+y", "-z"]
    want = [r.render(vol, view=v) for v in views]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda v: r.render(vol, view=v), views))
    assert all(np.array_equal(a, b) for a, b in zip(got, want))


def test_gpu_errors_raise_the_cli_message(engine_crop):
    # No such device, whether or not a Vulkan driver is there: a GpuError.
    path, _ = engine_crop
    with pytest.raises(ocray.GpuError) as e:
        ocray.Renderer("vulkan", device="no-such-device")
    assert isinstance(e.value, RuntimeError)
    assert str(e.value) == cli_error(path, "--backend", "vulkan", "--device", "no-such-device")


def test_empty_frame_warns_as_the_cli(tmp_path):
    thin = np.full((1, 6, 8), 200, dtype=np.uint8)
    path = tmp_path / "thin_8x6x1_uint8.raw"
    thin.tofile(path)
    out = tmp_path / "cli.npy"
    p = cli("render", path, "-o", out)
    assert p.returncode == 0, p.stderr
    with pytest.warns(ocray.RenderWarning) as record:
        img = ocray.render(thin)
    assert [f"ocray: warning: {w.message}" for w in record] == p.stderr.splitlines()
    assert np.array_equal(img, np.load(out))


@pytest.mark.parametrize("kwargs,args", [
    ({"tf_preset": "CT-Bone", "view": "+y"}, ["--tf-preset", "CT-Bone", "--view", "+y"]),
    ({"window": 400, "level": 40, "view_dir": (1, 2, 0.5), "size": (100, 90)},
     ["--window", "400", "--level", "40", "--view-dir", "1,2,0.5", "--size", "100,90"]),
])
def test_nifti_with_data_value_tfs_matches_cli(tmp_path, kwargs, args):
    # A scaled CT (HU): Slicer's preset and a window are in data values.
    path = DATA / "CT_AVM.nii.gz"
    got = ocray.render(ocray.load(path), **kwargs)
    assert np.array_equal(got, cli_image(tmp_path, path, *args))


def test_anatomical_view_as_the_cli(tmp_path):
    path = DATA / "CT_AVM.nii.gz"
    vol = ocray.load(path)
    out = tmp_path / "cli.npy"
    p = cli("render", path, "--view", "anterior", "-o", out)
    if p.returncode == 0:
        # The loader states the orientation: the same picture.
        want = np.load(out)
        assert np.array_equal(ocray.render(vol, view="anterior"), want)
    else:
        with pytest.raises(ocray.InputError) as e:
            ocray.render(vol, view="anterior")
        assert str(e.value) == cli_error(path, "--view", "anterior")


def test_load_names_the_frame_of_a_4d_file_and_picks_a_series():
    four = ROOT / "tests" / "fixtures" / "nifti1_4d_u8.nii"
    with pytest.warns(ocray.RenderWarning, match="holds 3 volumes"):
        v0 = ocray.load(four)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v2 = ocray.load(four, frame=2)
    assert v0.dims == v2.dims and not np.array_equal(v0.array, v2.array)
    two = ROOT / "tests" / "fixtures" / "dicom" / "two_series"
    with pytest.raises(ocray.Error, match="series"):
        ocray.load(two)
