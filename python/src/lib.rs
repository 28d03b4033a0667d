//! `ocray._ocray`: the native part of the `ocray` Python package
//! (`ocray/__init__.py` wraps it with the documented signatures).
//!
//! It only translates: every option is checked and every message written
//! by the library (`ocray::options`, the loaders, the backends), so Python
//! users get the command line's behaviour and one-line messages. The GIL
//! is released while loading and rendering.

use numpy::{PyArray1, PyArray3, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use ocray::backends::{BackendError, GpuOptions};
use ocray::correction::Correction;
use ocray::options::{RenderOptions, TfChoiceError, TfOptions, ViewOptions, VolumeOptions};
use ocray::render::{Backend as RenderBackend, RenderError};
use ocray::tf::{self, ControlPoint, TfError, TransferFunction};
use ocray::volume::{self, DType, Endian, Voxels};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyType};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// Which of the package's exception classes an error raises.
#[derive(Clone, Copy)]
enum Kind {
    /// `ocray.InputError` (a `ValueError`): the user's options.
    Input,
    /// `ocray.FileError` (an `OSError`): a file that cannot be read or used.
    File,
    /// `ocray.GpuError` (a `RuntimeError`): the Vulkan backend failed.
    Gpu,
    /// `ocray.InternalError` (a `RuntimeError`): anything else.
    Internal,
}

/// The exception of `kind` carrying `msg`. The classes live in
/// `ocray/__init__.py` (Python gives them two bases each); where the
/// package is not importable the built-in base is raised instead.
fn error(py: Python<'_>, kind: Kind, msg: impl Into<String>) -> PyErr {
    let msg = msg.into();
    let name = match kind {
        Kind::Input => "InputError",
        Kind::File => "FileError",
        Kind::Gpu => "GpuError",
        Kind::Internal => "InternalError",
    };
    let class = py.import("ocray").and_then(|m| m.getattr(name)).and_then(|c| Ok(c.downcast_into::<PyType>()?));
    match class {
        Ok(c) => PyErr::from_type(c, msg),
        Err(_) => match kind {
            Kind::Input => PyValueError::new_err(msg),
            Kind::File => PyOSError::new_err(msg),
            Kind::Gpu | Kind::Internal => PyRuntimeError::new_err(msg),
        },
    }
}

/// A render error by its kind: bad parameters are the user's, the GPU's
/// failures a `GpuError`, the rest internal.
fn render_error(py: Python<'_>, e: RenderError) -> PyErr {
    let kind = match &e {
        RenderError::Params(_) => Kind::Input,
        RenderError::Backend(b) if b.backend() == "vulkan" => Kind::Gpu,
        _ => Kind::Internal,
    };
    error(py, kind, e.to_string())
}

/// A TF error: a file that cannot be read is a `FileError`, the rest
/// (not JSON, unsorted points, ...) the user's input.
fn tf_error(py: Python<'_>, e: TfError) -> PyErr {
    let kind = if matches!(e.problem(), TfError::Io(_)) { Kind::File } else { Kind::Input };
    error(py, kind, e.to_string())
}

/// A volume, as loaded or built from a NumPy array (shared, never copied,
/// between renders: a backend keeps its upload of it by its id).
#[pyclass(frozen, module = "ocray")]
struct Volume {
    inner: Arc<volume::Volume>,
}

/// NumPy's name of a voxel type.
fn numpy_name(d: DType) -> &'static str {
    match d {
        DType::U8 => "uint8",
        DType::U16 => "uint16",
        DType::I16 => "int16",
        DType::F32 => "float32",
    }
}

/// A `[z, y, x]` C-order NumPy array of `T` as the library's `(dims, voxels)`;
/// `None` when `obj` is not a 3-D array of `T`.
fn voxels_of<T: numpy::Element + Copy>(
    obj: &Bound<'_, PyAny>,
    wrap: fn(Vec<T>) -> Voxels,
) -> Option<([usize; 3], Voxels)> {
    let a = obj.downcast::<PyArray3<T>>().ok()?;
    let ro = a.readonly();
    let view = ro.as_array();
    let (z, y, x) = view.dim();
    // Logical C order is x fastest, the library's order, whatever the strides.
    Some(([x, y, z], wrap(view.iter().copied().collect())))
}

/// The volume of a NumPy array in C order `[z, y, x]`.
fn volume_of_array(py: Python<'_>, obj: &Bound<'_, PyAny>, spacing: [f64; 3]) -> PyResult<volume::Volume> {
    let Ok(untyped) = obj.downcast::<PyUntypedArray>() else {
        return Err(PyTypeError::new_err(format!(
            "expected an ocray.Volume or a 3-D NumPy array, got {}",
            obj.get_type().name()?
        )));
    };
    if untyped.ndim() != 3 {
        return Err(error(
            py,
            Kind::Input,
            format!("expected a 3-D array [z, y, x], got {} dimensions", untyped.ndim()),
        ));
    }
    let parts = voxels_of::<u8>(obj, Voxels::U8)
        .or_else(|| voxels_of::<u16>(obj, Voxels::U16))
        .or_else(|| voxels_of::<i16>(obj, Voxels::I16))
        .or_else(|| voxels_of::<f32>(obj, Voxels::F32));
    let Some((dims, voxels)) = parts else {
        return Err(error(
            py,
            Kind::Input,
            format!("unsupported dtype {}: use uint8, uint16, int16 or float32", untyped.dtype()),
        ));
    };
    py.allow_threads(|| volume::Volume::new(dims, spacing, voxels)).map_err(|e| error(py, Kind::Input, e.to_string()))
}

#[pymethods]
impl Volume {
    /// A volume from a 3-D NumPy array in C order `[z, y, x]` (uint8,
    /// uint16, int16 or float32; the voxels are copied) and its spacing.
    #[new]
    #[pyo3(signature = (array, spacing = None))]
    fn new(py: Python<'_>, array: &Bound<'_, PyAny>, spacing: Option<[f64; 3]>) -> PyResult<Volume> {
        let vol = volume_of_array(py, array, spacing.unwrap_or([1.0; 3]))?;
        Ok(Volume { inner: Arc::new(vol) })
    }

    /// The voxels as a new NumPy array in C order `[z, y, x]`, stored type.
    #[getter]
    fn array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let [x, y, z] = self.inner.dims();
        let flat = match self.inner.voxels() {
            Voxels::U8(v) => PyArray1::from_slice(py, v).into_any(),
            Voxels::U16(v) => PyArray1::from_slice(py, v).into_any(),
            Voxels::I16(v) => PyArray1::from_slice(py, v).into_any(),
            Voxels::F32(v) => PyArray1::from_slice(py, v).into_any(),
        };
        flat.call_method1("reshape", ((z, y, x),))
    }

    /// Lattice size `(x, y, z)`.
    #[getter]
    fn dims(&self) -> (usize, usize, usize) {
        let [x, y, z] = self.inner.dims();
        (x, y, z)
    }

    /// Physical voxel spacing `(x, y, z)`.
    #[getter]
    fn spacing(&self) -> (f64, f64, f64) {
        let [x, y, z] = self.inner.spacing();
        (x, y, z)
    }

    /// The stored type's NumPy name (`uint8`, `uint16`, `int16`, `float32`).
    #[getter]
    fn dtype(&self) -> &'static str {
        numpy_name(self.inner.dtype())
    }

    /// The 4×4 index-to-RAS+ matrix (NumPy float64), or None where the
    /// file states no orientation.
    #[getter]
    fn transform<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(t) = self.inner.transform() else { return Ok(None) };
        let flat: Vec<f64> = t.rows().iter().flatten().copied().collect();
        Ok(Some(PyArray1::from_vec(py, flat).into_any().call_method1("reshape", ((4, 4),))?))
    }

    /// The value scaling `(slope, inter)` (NIfTI's), or None.
    #[getter]
    fn scaling(&self) -> Option<(f32, f32)> {
        self.inner.scaling().map(|s| (s.slope, s.inter))
    }

    /// `(min, max)` of the values, scaling applied.
    #[getter]
    fn value_range(&self, py: Python<'_>) -> (f64, f64) {
        let vol = &self.inner;
        py.allow_threads(|| vol.value_range())
    }

    /// `(lo, hi)` that map to s = 0 and 1 by default (SPEC 1).
    #[getter]
    fn default_lo_hi(&self, py: Python<'_>) -> (f64, f64) {
        let vol = &self.inner;
        py.allow_threads(|| vol.default_lo_hi())
    }

    fn __repr__(&self) -> String {
        let [x, y, z] = self.inner.dims();
        let [sx, sy, sz] = self.inner.spacing();
        format!("ocray.Volume(dims=({x}, {y}, {z}), dtype={}, spacing=({sx:?}, {sy:?}, {sz:?}))", self.dtype())
    }
}

/// Loads a volume file (raw, NRRD, NIfTI-1, DICOM) as the CLI does.
#[pyfunction]
#[pyo3(signature = (path, dims, dtype, endian, header, spacing, allow_external_data, frame, series, allow_uneven))]
#[allow(clippy::too_many_arguments)] // the CLI's options, one each
fn load(
    py: Python<'_>,
    path: PathBuf,
    dims: Option<[usize; 3]>,
    dtype: Option<String>,
    endian: Option<String>,
    header: Option<u64>,
    spacing: Option<[f64; 3]>,
    allow_external_data: bool,
    frame: Option<usize>,
    series: Option<String>,
    allow_uneven: bool,
) -> PyResult<(Volume, Vec<String>)> {
    let endian = match endian.as_deref() {
        None => None,
        Some("little") => Some(Endian::Little),
        Some("big") => Some(Endian::Big),
        Some(other) => return Err(error(py, Kind::Input, format!("unknown endian '{other}': use little or big"))),
    };
    if let Some(s) = spacing.filter(|s| s.iter().any(|v| !(v.is_finite() && *v > 0.0))) {
        // Checked here so that the user's spacing is not reported as a bad file.
        let e = volume::VolumeError::BadSpacing(s[0], s[1], s[2]);
        return Err(error(py, Kind::Input, format!("{}: {e}", path.display())));
    }
    let opts = VolumeOptions { dims, dtype, endian, header, spacing, allow_external_data, frame, series, allow_uneven }
        .load_options(&path)
        .map_err(|m| error(py, Kind::Input, m))?;
    // Every load error names the file: it cannot be used as asked.
    let (vol, mut warnings) = py
        .allow_threads(|| volume::load_with_warnings(&path, &opts))
        .map_err(|e| error(py, Kind::File, e.to_string()))?;
    warnings.extend(ocray::options::frames_warning(&path, frame));
    Ok((Volume { inner: Arc::new(vol) }, warnings))
}

/// The built-in TF presets as `(name, description)`: `auto`, ocray's (in
/// s), then 3D Slicer's (in data values), as `ocray presets` lists them.
#[pyfunction]
fn presets() -> Vec<(&'static str, &'static str)> {
    tf::catalogue().into_iter().map(|(name, description, _)| (name, description)).collect()
}

/// A rendering backend that keeps its state (Vulkan context, uploaded
/// volume, tables) from one render to the next.
#[pyclass(frozen, module = "ocray._ocray")]
struct Backend {
    /// Locked for a render (the GIL is released meanwhile).
    inner: Mutex<Box<dyn RenderBackend>>,
    name: String,
}

/// `opts[key]`, None where missing or None; a wrong type is a `TypeError`
/// naming the keyword.
fn get<'py, T: FromPyObject<'py>>(opts: &Bound<'py, PyDict>, key: &str) -> PyResult<Option<T>> {
    match opts.get_item(key)? {
        Some(v) if !v.is_none() => v.extract().map(Some).map_err(|e| {
            PyTypeError::new_err(format!("{key}={}: {e}", v.repr().map_or_else(|_| "?".into(), |r| r.to_string())))
        }),
        _ => Ok(None),
    }
}

/// The TF: a file (`tf_name`, `tf_rescale` for a file of ParaView
/// presets), a window and level, a preset by name, or a list of
/// `[s, r, g, b, a]` points; `auto` (from the histogram) by default, the
/// CLI's for a volume file.
fn transfer_function(
    py: Python<'_>,
    opts: &Bound<'_, PyDict>,
    vol: &volume::Volume,
    lo: f64,
    hi: f64,
) -> PyResult<(TransferFunction, Vec<String>)> {
    let mut choice = TfOptions {
        tf: None,
        tf_name: get(opts, "tf_name")?,
        tf_rescale: get(opts, "tf_rescale")?,
        tf_preset: get(opts, "tf_preset")?,
        window: get(opts, "window")?,
        level: get(opts, "level")?,
    };
    if let Some(t) = opts.get_item("tf")?.filter(|t| !t.is_none()) {
        if t.is_instance_of::<PyString>() || t.hasattr("__fspath__")? {
            choice.tf = Some(t.extract()?);
        } else {
            let rows: Vec<[f64; 5]> = t
                .extract()
                .map_err(|_| PyTypeError::new_err("tf: expected a file path or a list of [s, r, g, b, a] points"))?;
            if choice != TfOptions::default() {
                return Err(error(
                    py,
                    Kind::Input,
                    "tf points cannot be combined with tf_preset, tf_name, tf_rescale or window/level",
                ));
            }
            let points = rows.iter().map(|r| ControlPoint { s: r[0], rgba: [r[1], r[2], r[3], r[4]] }).collect();
            return Ok((TransferFunction::from_points(points).map_err(|e| tf_error(py, e))?, vec![]));
        }
    }
    py.allow_threads(|| choice.transfer_function(vol, lo, hi, "auto")).map_err(|e| match e {
        TfChoiceError::File(e) => tf_error(py, e),
        TfChoiceError::Input(m) => error(py, Kind::Input, m),
    })
}

#[pymethods]
impl Backend {
    /// Opens backend `name` (`cpu`, `vulkan`, `reference`) with the CLI's
    /// Vulkan options.
    #[new]
    #[pyo3(signature = (name, gpu_mode, device, gpu_memory, validate, gpu_tables, pipeline_cache))]
    #[allow(clippy::too_many_arguments)] // the CLI's Vulkan options, one each
    fn new(
        py: Python<'_>,
        name: String,
        gpu_mode: Option<String>,
        device: Option<String>,
        gpu_memory: Option<u64>,
        validate: bool,
        gpu_tables: bool,
        pipeline_cache: bool,
    ) -> PyResult<Backend> {
        let gpu = GpuOptions {
            device,
            mode: gpu_mode,
            memory_mib: gpu_memory,
            validate,
            no_pipeline_cache: !pipeline_cache,
            no_tables: !gpu_tables,
            workgroup: None,
        };
        // Opening a Vulkan device takes a while: without the GIL.
        let backend = py.allow_threads(|| ocray::backends::make_backend(&name, &gpu)).map_err(|e| match e {
            BackendError::Input(m) => error(py, Kind::Input, m),
            BackendError::Gpu(g) => error(py, Kind::Gpu, g.to_string()),
        })?;
        let name = backend.name().to_string();
        Ok(Backend { inner: Mutex::new(backend), name })
    }

    /// The backend's short name.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Renders `volume` (an `ocray.Volume` or a 3-D NumPy array) with the
    /// options in `opts` (the keywords of `ocray.Renderer.render`); returns
    /// the `(H, W, 4)` float32 image as the CLI's `.npy` holds it and the
    /// warnings.
    fn render<'py>(
        &self,
        py: Python<'py>,
        volume: &Bound<'py, PyAny>,
        opts: &Bound<'py, PyDict>,
    ) -> PyResult<(Bound<'py, PyAny>, Vec<String>)> {
        let spacing: Option<[f64; 3]> = get(opts, "spacing")?;
        let vol = match volume.downcast::<Volume>() {
            Ok(_) if spacing.is_some() => {
                return Err(error(
                    py,
                    Kind::Input,
                    "spacing applies to NumPy arrays; load the file with spacing=... instead",
                ));
            }
            Ok(v) => v.get().inner.clone(),
            Err(_) => Arc::new(volume_of_array(py, volume, spacing.unwrap_or([1.0; 3]))?),
        };
        let options = RenderOptions {
            oversample: get(opts, "N")?,
            correction: get(opts, "correction")?,
            shading: get(opts, "shading")?.unwrap_or(true),
            ert: get(opts, "ert")?.unwrap_or(true),
            skipping: get(opts, "skipping")?.unwrap_or(true),
            view: ViewOptions {
                view: get(opts, "view")?,
                view_dir: get(opts, "view_dir")?,
                azimuth: get(opts, "azimuth")?,
                elevation: get(opts, "elevation")?,
                up: get(opts, "up")?,
                size: get(opts, "size")?,
                pixel_spacing: get(opts, "pixel_spacing")?,
                opacity_unit_distance: get(opts, "opacity_unit_distance")?,
                projection: get(opts, "projection")?,
                fov: get(opts, "fov")?,
                eye: get(opts, "eye")?,
                look_at: get(opts, "look_at")?,
            },
            background: get(opts, "background")?.unwrap_or([0.0; 3]),
            lo: get(opts, "lo")?,
            hi: get(opts, "hi")?,
            threads: get(opts, "threads")?,
            crop: get(opts, "crop")?,
            crop_ras: get(opts, "crop_ras")?,
            clip: get(opts, "clip")?.unwrap_or_default(),
            slab: get(opts, "slab")?,
            blend: get(opts, "blend")?,
        };
        // The CLI's defaults for a volume file: N = 1, CTF.
        let params = options.params(1, Correction::Ctf).map_err(|m| error(py, Kind::Input, m))?;
        let (lo, hi) = params.lo_hi(&vol);
        let (tf, mut warnings) = transfer_function(py, opts, &vol, lo, hi)?;
        let result = py.allow_threads(|| {
            // A panic in an earlier render leaves the backend usable.
            let mut backend = self.inner.lock().unwrap_or_else(|p| p.into_inner());
            // As the CLI: anatomical views resolved, mirrored pictures flipped.
            let frame = ocray::render::render_frame(backend.as_mut(), &vol, &tf, &params);
            (frame, backend.take_warnings())
        });
        let frame = result.0.map_err(|e| render_error(py, e))?;
        warnings.extend(result.1);
        warnings.extend(ocray::options::frame_warning(&vol, &frame));
        let img = &frame.image;
        // Exactly the CLI's .npy: colour I + T·background, alpha 1 - T, unclamped.
        let flat: Vec<f32> = img.over_background(params.background).into_iter().flatten().collect();
        let array = PyArray1::from_vec(py, flat).into_any().call_method1("reshape", ((img.height, img.width, 4),))?;
        Ok((array, warnings))
    }
}

/// A running viewer (`ocray view`'s server) in this process's background
/// threads.
#[pyclass(frozen, module = "ocray._ocray")]
struct Viewer {
    inner: Mutex<Option<ocray::view::Viewer>>,
    url: String,
    port: u16,
}

#[pymethods]
impl Viewer {
    /// Serves `volumes` (named `names`, from files `paths`, "" for arrays)
    /// with the starting view `start` (request keys as JSON text) on a new
    /// backend `backend`.
    #[new]
    #[pyo3(signature = (volumes, names, paths, start, host, port, token, base_url, allow_origins, backend, gpu_mode, device, threads))]
    #[allow(clippy::too_many_arguments)] // `ocray view`'s options, one each
    fn new(
        py: Python<'_>,
        volumes: Vec<PyRef<'_, Volume>>,
        names: Vec<String>,
        paths: Vec<String>,
        start: String,
        host: String,
        port: u16,
        token: Option<String>,
        base_url: String,
        allow_origins: Vec<String>,
        backend: String,
        gpu_mode: Option<String>,
        device: Option<String>,
        threads: Option<usize>,
    ) -> PyResult<Viewer> {
        let start: serde_json::Map<String, serde_json::Value> =
            serde_json::from_str(&start).map_err(|e| error(py, Kind::Input, format!("the starting view: {e}")))?;
        let host: std::net::IpAddr = host
            .trim_start_matches('[')
            .trim_end_matches(']')
            .parse()
            .map_err(|_| error(py, Kind::Input, format!("host '{host}': not an IP address")))?;
        let token = match token {
            Some(t) => t,
            None => ocray::view::random_token().map_err(|e| error(py, Kind::Internal, e.to_string()))?,
        };
        let served: Vec<ocray::view::frames::Served> = volumes
            .iter()
            .zip(names.into_iter().zip(paths))
            .enumerate()
            .map(|(i, (v, (name, path)))| ocray::view::frames::Served {
                id: i.to_string(),
                name,
                path,
                volume: v.inner.clone(),
                default_n: 1,
                default_tf: "auto",
            })
            .collect();
        let gpu = GpuOptions { device, mode: gpu_mode, ..GpuOptions::default() };
        let backend = py.allow_threads(|| ocray::backends::make_backend(&backend, &gpu)).map_err(|e| match e {
            BackendError::Input(m) => error(py, Kind::Input, m),
            BackendError::Gpu(g) => error(py, Kind::Gpu, g.to_string()),
        })?;
        let config = ocray::view::ViewConfig { host, port, token, base_url, start, threads, allow_origins };
        let viewer = py.allow_threads(|| ocray::view::Viewer::start(config, served, backend)).map_err(|e| match e {
            ocray::view::ViewError::Runtime(e) => error(py, Kind::Internal, e.to_string()),
            other => error(py, Kind::Input, other.to_string()),
        })?;
        let (url, port) = (viewer.url().to_string(), viewer.addr().port());
        Ok(Viewer { inner: Mutex::new(Some(viewer)), url, port })
    }

    /// The page's URL with its token.
    #[getter]
    fn url(&self) -> &str {
        &self.url
    }

    /// The port it listens on.
    #[getter]
    fn port(&self) -> u16 {
        self.port
    }

    /// Stops serving (again: nothing).
    fn stop(&self, py: Python<'_>) {
        let viewer = self.inner.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(v) = viewer {
            py.allow_threads(|| v.stop());
        }
    }
}

/// The module `ocray._ocray`.
#[pymodule]
fn _ocray(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Volume>()?;
    m.add_class::<Backend>()?;
    m.add_class::<Viewer>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    Ok(())
}
