"""ocray: a headless volume ray caster with exact opacity correction.

    import ocray
    vol = ocray.load("engine_256x256x128_uint8.raw")
    img = ocray.render(vol, tf_preset="engine", N=5, view_dir=(1, 0.6, 2))
    img.shape, img.dtype          # (H, W, 4) float32, as the CLI's .npy

``load`` reads what ``ocray render`` reads (raw, NRRD, NIfTI-1, DICOM) with
the same options; ``render`` takes the CLI's render options as keywords and
returns exactly the numbers its ``.npy`` output holds (colour
``I + T*background`` and alpha ``1 - T``, before clamping). A ``Renderer``
keeps its backend (Vulkan device, uploaded volume, tables) between renders.
Errors carry the CLI's one-line messages.
"""

import html as _html
import json as _json
import os
import warnings as _warnings

__all__ = [
    "Error",
    "InputError",
    "FileError",
    "GpuError",
    "InternalError",
    "RenderWarning",
    "Volume",
    "Renderer",
    "load",
    "render",
    "presets",
    "view",
    "Viewer",
]


class Error(Exception):
    """Base class of every error ocray raises."""


class InputError(Error, ValueError):
    """A bad option or argument (the CLI's exit status 2)."""


class FileError(Error, OSError):
    """A file that cannot be read or used (a volume, a TF file)."""


class GpuError(Error, RuntimeError):
    """The Vulkan backend failed or refused (no device, a failed call)."""


class InternalError(Error, RuntimeError):
    """A failure the user did not cause (the CLI's exit status 1)."""


class RenderWarning(UserWarning):
    """A warning the CLI prints on stderr (a TF read approximately, say)."""


# Imported after the error classes: the native module raises them.
from ._ocray import Volume, presets  # noqa: E402
from . import _ocray  # noqa: E402


def load(path, *, dims=None, dtype=None, endian=None, header=None, spacing=None,
         allow_external_data=False, frame=None, series=None, allow_uneven=False):
    """Loads a volume file as ``ocray render`` does.

    ``dims`` (x, y, z), ``dtype`` (u8|u16|i16|f32 or uint8, ...), ``endian``
    ("little" or "big") and ``header`` (bytes to skip) are for raw files
    whose name does not say them (``name_XxYxZ_type.raw``); ``spacing``
    (x, y, z) overrides the file's; ``frame`` picks the 0-based frame of a
    4-D volume; ``series`` the DICOM series (UID) of a folder holding
    several, ``allow_uneven`` a DICOM series with uneven gaps (spaced by the
    mean gap). Returns a ``Volume``; its ``.array`` is C order ``[z, y, x]``
    in the stored type. The loader's warnings come as ``RenderWarning``.
    """
    vol, warnings = _ocray.load(os.fspath(path), dims, dtype, endian, header, spacing,
                                bool(allow_external_data), frame, series, bool(allow_uneven))
    for w in warnings:
        _warnings.warn(w, RenderWarning, stacklevel=2)
    return vol


class Renderer:
    """A backend kept between renders: ``cpu``, ``vulkan`` or ``reference``.

    A Vulkan renderer opens its device once and keeps the last volume it
    uploaded (render the same ``Volume`` object again to reuse it) and its
    tables. ``threads`` is the default for ``render(threads=...)``; the
    other keywords are the CLI's Vulkan options.
    """

    def __init__(self, backend="cpu", *, gpu_mode=None, threads=None, device=None,
                 gpu_memory=None, validate=False, gpu_tables=True, pipeline_cache=True):
        self._backend = _ocray.Backend(
            backend, gpu_mode, None if device is None else str(device), gpu_memory,
            bool(validate), bool(gpu_tables), bool(pipeline_cache))
        self.threads = threads

    @property
    def backend(self):
        """The backend's name (``cpu``, ``vulkan``, ``reference``)."""
        return self._backend.name

    def render(self, volume, *, tf=None, tf_preset=None, tf_name=None, tf_rescale=None,
               window=None, level=None, N=1, correction="ctf", shading=True,
               ert=True, skipping=True, view=None, view_dir=None, azimuth=None, elevation=None,
               up=None, size=None, pixel_spacing=None, opacity_unit_distance=None,
               projection=None, fov=None, eye=None, look_at=None, crop=None, crop_ras=None,
               clip=None, slab=None, blend=None,
               background=(0.0, 0.0, 0.0), lo=None, hi=None, threads=None, spacing=None):
        """Renders ``volume`` and returns the ``(H, W, 4)`` float32 image.

        ``volume`` is a ``Volume`` or a 3-D NumPy array in C order
        ``[z, y, x]`` (uint8, uint16, int16, float32) with voxel ``spacing``
        (x, y, z; default 1, 1, 1). The keywords are ``ocray render``'s
        options: ``tf`` a TF file (SPEC JSON or ParaView; or a list of
        ``[s, r, g, b, a]`` points) with ``tf_name`` (the preset of that
        name in a file of many) and ``tf_rescale`` (bool), ``tf_preset`` a
        preset name (ocray's or 3D Slicer's; default ``auto``, from
        the histogram, as the CLI's),
        ``window`` and ``level`` a grey ramp in data values, ``N`` samples
        per cell, ``correction`` (none|classic|ctf-quadratic|ctf), ``view``
        an axis view (``+z`` when nothing else is given) or an anatomical
        one (anterior, posterior, left, right, superior, inferior),
        ``view_dir`` (x, y, z) or ``azimuth``
        and ``elevation`` in degrees, ``up`` (x, y, z), ``size`` (W, H),
        ``pixel_spacing``, ``opacity_unit_distance``, ``projection``
        (orthographic|perspective) with ``fov`` in degrees, ``eye`` and
        ``look_at`` (x, y, z, physical), ``crop`` (x0, x1, y0, y1, z0, z1)
        in index units or ``crop_ras`` (r0, r1, a0, a1, s0, s1) in the
        file's RAS millimetres, ``clip`` a list of planes (px, py, pz, nx,
        ny, nz; the side the normal points to is kept), ``slab`` a
        thickness about the look-at point, ``blend``
        (composite|mip|minip|average), ``background``
        (r, g, b), ``lo`` and ``hi`` the values mapped to s = 0 and 1,
        ``threads``. The result holds colour ``I + T*background`` and alpha
        ``1 - T`` before clamping, exactly as the CLI's ``.npy``; warnings
        come as ``RenderWarning``.
        """
        opts = {
            "tf": tf, "tf_preset": tf_preset, "tf_name": tf_name, "tf_rescale": tf_rescale,
            "window": window, "level": level, "N": N, "correction": correction,
            "shading": shading, "ert": ert, "skipping": skipping, "view": view,
            "view_dir": view_dir, "azimuth": azimuth, "elevation": elevation, "up": up,
            "size": size, "pixel_spacing": pixel_spacing,
            "opacity_unit_distance": opacity_unit_distance, "background": background,
            "projection": projection, "fov": fov, "eye": eye, "look_at": look_at,
            "crop": crop, "crop_ras": crop_ras, "clip": clip, "slab": slab, "blend": blend,
            "lo": lo, "hi": hi, "threads": self.threads if threads is None else threads,
            "spacing": spacing,
        }
        image, warnings = self._backend.render(volume, opts)
        for w in warnings:
            _warnings.warn(w, RenderWarning, stacklevel=2)
        return image


def render(volume, *, backend="cpu", gpu_mode=None, **options):
    """Renders ``volume`` once with a new ``Renderer(backend, gpu_mode=...)``.

    Takes the keywords of ``Renderer.render``; for many renders keep a
    ``Renderer`` instead (a Vulkan device opens once).
    """
    return Renderer(backend, gpu_mode=gpu_mode).render(volume, **options)


def _start_value(key, value):
    """A keyword's value as a request key's (docs/viewer.md)."""
    if key == "tf":
        if isinstance(value, (str, os.PathLike)):
            with open(os.fspath(value), encoding="utf-8") as f:
                return _json.load(f)
        if isinstance(value, (list, tuple)) and value and isinstance(value[0], (list, tuple)):
            return {"points": [list(p) for p in value]}
        return value
    if isinstance(value, tuple):
        return [list(v) if isinstance(v, tuple) else v for v in value]
    if isinstance(value, list):
        return [list(v) if isinstance(v, tuple) else v for v in value]
    return value


class Viewer:
    """A running viewer: ``ocray view``'s server in background threads.

    ``url`` is the page's address with its token (behind a proxy, the
    ``base_url`` path with it); in Jupyter the object shows the page
    inline. ``stop()`` ends it (also on ``with`` exit).
    """

    def __init__(self, native, base_url, height):
        self._native = native
        self._height = height
        token = native.url.split("?token=", 1)[1]
        if base_url:
            prefix = base_url.format(port=native.port)
            if not prefix.endswith("/"):
                prefix += "/"
            self.url = prefix + "?token=" + token
        else:
            self.url = native.url

    @property
    def port(self):
        """The port the server listens on."""
        return self._native.port

    def stop(self):
        """Stops serving; open pages lose their connection."""
        self._native.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def __repr__(self):
        return f"<ocray.Viewer {self.url}>"

    def _repr_html_(self):
        src = _html.escape(self.url, quote=True)
        return (f'<iframe src="{src}" width="100%" height="{int(self._height)}" '
                f'style="border:0" allow="clipboard-write"></iframe>')


def view(*volumes, backend="cpu", host="127.0.0.1", port=0, token=None, base_url=None,
         allow_origin=None, gpu_mode=None, device=None, threads=None, height=720, spacing=None,
         **options):
    """Serves ``volumes`` to a browser as ``ocray view`` does; returns a ``Viewer``.

    Each volume is a file name (loaded as ``load`` loads it), a ``Volume``
    or a 3-D NumPy array (with ``spacing``). The other keywords are
    ``Renderer.render``'s, the page's starting view (``tf`` a file, a dict
    or a list of points). ``host`` (default the loopback), ``port`` (0: a
    free one) and ``token`` (default random) are the server's; ``base_url``
    is the path the page is reached under behind a proxy, ``{port}``
    filled in (jupyter-server-proxy: ``"/proxy/{port}/"``), and
    ``allow_origin`` the proxy's origin (``"https://hub.example.org"``),
    whose pages may then use the server. ``height`` is the inline frame's
    in Jupyter.
    """
    if not volumes:
        raise InputError("view needs a volume (a file name, an ocray.Volume or a NumPy array)")
    vols, names, paths = [], [], []
    for i, v in enumerate(volumes):
        if isinstance(v, (str, os.PathLike)):
            vols.append(load(v))
            names.append(os.path.basename(os.fspath(v)))
            paths.append(os.path.abspath(os.fspath(v)))
        elif isinstance(v, Volume):
            vols.append(v)
            names.append(f"volume {i}")
            paths.append("")
        else:
            vols.append(Volume(v, spacing))
            names.append(f"array {i}")
            paths.append("")
    start = {}
    for k, v in options.items():
        if v is None:
            continue
        start[k if k == "N" else k.replace("_", "-")] = _start_value(k, v)
    origins = [] if allow_origin is None else (
        [allow_origin] if isinstance(allow_origin, str) else list(allow_origin))
    native = _ocray.Viewer(vols, names, paths, _json.dumps(start), str(host), int(port), token,
                           "/", origins, backend, gpu_mode, None if device is None else str(device),
                           threads)
    return Viewer(native, base_url, height)
