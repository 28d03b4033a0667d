//! The viewer's render worker: a decoded request on one of the served
//! volumes becomes an encoded image, its stage times and its camera. One
//! [`Renderer`] owns the backend, so renders run one at a time, and keeps
//! the TFs it made (an `auto` TF reads the whole histogram) between frames.

use super::request::{check_frame_bytes, check_size, Format, Request};
use crate::correction::Correction;
use crate::image_io::{encode_jpeg, encode_png, npy_bytes};
use crate::render::{camera_json, render_frame, Backend, RenderParams};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Instant;

/// A volume the server serves.
pub struct Served {
    /// Its id in the protocol (`"0"`, `"1"`, ...).
    pub id: String,
    /// The file's name (or the phantom's).
    pub name: String,
    /// The path as the command line gave it (for "Copy command"; empty for
    /// the built-in phantom).
    pub path: String,
    /// The voxels.
    pub volume: Arc<Volume>,
    /// `ocray render`'s default N for it (1, or 5 for the phantom).
    pub default_n: usize,
    /// `ocray render`'s default TF preset (`auto`, or `phantom`).
    pub default_tf: &'static str,
}

/// Why a request was not answered with an image: the client's fault (4xx)
/// or the server's (5xx).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ApiError {
    /// The HTTP status.
    pub status: u16,
    /// One line.
    pub message: String,
}

impl ApiError {
    /// A bad request (400).
    pub fn bad(message: impl Into<String>) -> ApiError {
        ApiError { status: 400, message: crate::view::one_line(&message.into()) }
    }

    /// A failure of the server (500).
    pub fn internal(message: impl Into<String>) -> ApiError {
        ApiError { status: 500, message: crate::view::one_line(&message.into()) }
    }
}

/// How good a frame is: the full-quality still, or a reduced frame while
/// the user drags.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Quality {
    /// The still, in the request's format.
    Still,
    /// A JPEG at `scale` (0.5–1) of the still's width and height.
    Drag {
        /// Fraction of the still's width and height.
        scale: f64,
        /// JPEG quality.
        quality: u8,
    },
}

/// An answered request.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// The image's format.
    pub format: Format,
    /// The encoded image.
    pub bytes: Vec<u8>,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// The fraction of the still's size (1 for a still).
    pub scale: f64,
    /// Stage times in milliseconds, in order: `setup`, `render`, the
    /// backend's stages, `encode`.
    pub timings: Vec<(String, f64)>,
    /// The camera, as `render --json` reports it.
    pub camera: Value,
    /// The TF's and the backend's warnings.
    pub warnings: Vec<String>,
}

impl Rendered {
    /// The timings as a JSON object (stage → ms).
    pub fn timings_json(&self) -> Value {
        Value::Object(self.timings.iter().map(|(k, v)| (k.clone(), json!(v))).collect())
    }

    /// The timings as a `Server-Timing` header's value.
    pub fn server_timing(&self) -> String {
        self.timings.iter().map(|(k, v)| format!("{k};dur={v:.3}")).collect::<Vec<_>>().join(", ")
    }
}

/// TFs kept between frames.
const TF_CACHE: usize = 8;

/// What a TF is made from: the volume's index, the normalisation's bits
/// and the choice (its debug text).
type TfKey = (usize, [u64; 2], String);

/// The render worker.
pub struct Renderer {
    backend: Box<dyn Backend>,
    volumes: Arc<Vec<Served>>,
    /// Recent TFs: (volume index, normalisation bits, the choice's key).
    tfs: Vec<(TfKey, Arc<TransferFunction>)>,
    /// The CPU backend's worker threads (the server's choice).
    threads: Option<usize>,
}

impl Renderer {
    /// A worker rendering `volumes` on `backend`.
    pub fn new(backend: Box<dyn Backend>, volumes: Arc<Vec<Served>>, threads: Option<usize>) -> Renderer {
        Renderer { backend, volumes, tfs: vec![], threads }
    }

    /// The backend's name.
    pub fn backend_name(&self) -> &str {
        self.backend.name()
    }

    /// The volume a request names (`None`: the first).
    fn served(&self, req: &Request) -> Result<(usize, &Served), ApiError> {
        match &req.volume {
            None => self.volumes.first().map(|v| (0, v)).ok_or_else(|| ApiError::bad("no volume is served")),
            Some(id) => self
                .volumes
                .iter()
                .enumerate()
                .find(|(_, v)| v.id == *id)
                .ok_or_else(|| ApiError::bad(format!("unknown volume '{id}' (see /api/volumes)"))),
        }
    }

    /// The request's parameters for its volume.
    fn params(&self, req: &Request, served: &Served) -> Result<RenderParams, ApiError> {
        let mut p = req.render.params(served.default_n, Correction::Ctf).map_err(ApiError::bad)?;
        p.threads = self.threads;
        Ok(p)
    }

    /// The request's TF (made once per volume, normalisation and choice).
    pub fn tf(&mut self, req: &Request) -> Result<(Arc<TransferFunction>, Vec<String>), ApiError> {
        let (index, served) = self.served(req)?;
        let lo_hi = self.params(req, served)?.lo_hi(&served.volume);
        self.tf_at(index, lo_hi, req)
    }

    /// The request's TF on volume `index` under the normalisation `lo, hi`.
    fn tf_at(
        &mut self,
        index: usize,
        (lo, hi): (f64, f64),
        req: &Request,
    ) -> Result<(Arc<TransferFunction>, Vec<String>), ApiError> {
        let served = &self.volumes[index];
        let vol = Arc::clone(&served.volume);
        let default_tf = served.default_tf;
        let key = (index, [lo.to_bits(), hi.to_bits()], format!("{:?}", req.tf));
        if let Some((_, tf)) = self.tfs.iter().find(|(k, _)| *k == key) {
            return Ok((Arc::clone(tf), vec![]));
        }
        let (tf, warnings) =
            req.tf.resolve((lo, hi), default_tf, |norm| crate::render::auto_tf(&vol, norm)).map_err(ApiError::bad)?;
        let tf = Arc::new(tf);
        if self.tfs.len() == TF_CACHE {
            self.tfs.remove(0);
        }
        self.tfs.push((key, Arc::clone(&tf)));
        Ok((tf, warnings))
    }

    /// The request's TF as SPEC JSON.
    pub fn tf_json(&mut self, req: &Request) -> Result<String, ApiError> {
        self.tf(req).map(|(tf, _)| crate::tf::to_json(&tf))
    }

    /// Renders and encodes one request.
    pub fn render(&mut self, req: &Request, quality: Quality) -> Result<Rendered, ApiError> {
        let start = Instant::now();
        let (index, served) = self.served(req)?;
        let vol = Arc::clone(&served.volume);
        let mut params = self.params(req, served)?;
        let lo_hi = params.lo_hi(&vol);
        let camera = camera_json(&vol, &params).map_err(|e| ApiError::bad(e.to_string()))?;
        let (w, h) = size_of(&camera);
        check_size(w, h).map_err(ApiError::bad)?;
        if quality == Quality::Still && req.format == Some(Format::Npy) {
            check_frame_bytes(w.saturating_mul(h).saturating_mul(16), (w, h), Format::Npy).map_err(ApiError::bad)?;
        }
        let scale = match quality {
            Quality::Still => 1.0,
            Quality::Drag { scale, .. } => scale.clamp(0.5, 1.0),
        };
        if scale < 1.0 {
            params = self.reduced(req, served, &camera, scale)?;
        }
        let (tf, mut warnings) = self.tf_at(index, lo_hi, req)?;
        let setup = start.elapsed().as_secs_f64();
        let frame = render_frame(self.backend.as_mut(), &vol, &tf, &params).map_err(|e| {
            if e.is_user_fixable() {
                ApiError::bad(e.to_string())
            } else {
                ApiError::internal(e.to_string())
            }
        })?;
        warnings.extend(self.backend.take_warnings());
        let camera = if scale < 1.0 { camera_json(&vol, &params).unwrap_or(camera) } else { camera };
        let mut timings = vec![("setup".to_string(), setup * 1e3), ("render".to_string(), frame.stats.seconds * 1e3)];
        match &frame.profile {
            Some(p) => timings.extend(p.totals().into_iter().map(|t| (format!("gpu-{}", t.stage), t.total_s * 1e3))),
            None => {
                let s = &frame.stats;
                timings.push(("tables".into(), s.setup_seconds * 1e3));
                timings.push(("march".into(), (s.seconds - s.setup_seconds).max(0.0) * 1e3));
            }
        }
        let t = Instant::now();
        let bg = params.background;
        let (format, bytes) = match quality {
            Quality::Drag { quality, .. } => (Format::Jpeg, encode_jpeg(&frame.image, bg, quality)),
            Quality::Still => match req.format.unwrap_or(Format::Png) {
                Format::Png => {
                    let mut out = vec![];
                    (Format::Png, encode_png(&mut out, &frame.image, bg, req.rgba, req.png16).map(|_| out))
                }
                Format::Jpeg => (Format::Jpeg, encode_jpeg(&frame.image, bg, req.quality.unwrap_or(90))),
                Format::Npy => (Format::Npy, Ok(npy_bytes(&frame.image, bg))),
            },
        };
        let bytes = bytes.map_err(|e| ApiError::internal(e.to_string()))?;
        check_frame_bytes(bytes.len(), (frame.image.width, frame.image.height), format).map_err(ApiError::bad)?;
        timings.push(("encode".into(), t.elapsed().as_secs_f64() * 1e3));
        Ok(Rendered {
            format,
            bytes,
            width: frame.image.width,
            height: frame.image.height,
            scale,
            timings,
            camera,
            warnings,
        })
    }

    /// The parameters of a frame at `scale` of the still's width and
    /// height with the same framing: the same centre, and in orthographic
    /// the pixel spacing scaled by `1 / scale` (the smaller of the two
    /// axes', so that neither side drops below `scale` of the still's),
    /// in perspective the same field of view.
    fn reduced(&self, req: &Request, served: &Served, camera: &Value, scale: f64) -> Result<RenderParams, ApiError> {
        let (w, h) = size_of(camera);
        let mut o = req.render.clone();
        match camera["pixel_spacing"].as_array() {
            Some(ps) => {
                let px = ps.first().and_then(Value::as_f64).unwrap_or(1.0);
                let py = ps.get(1).and_then(Value::as_f64).unwrap_or(px);
                let d = px.min(py) / scale;
                let side = |n: usize, p: f64| ((n as f64 * p / d).round() as usize).max(1);
                o.view.size = Some((side(w, px), side(h, py)));
                o.view.pixel_spacing = Some(d);
            }
            None => {
                let side = |n: usize| ((n as f64 * scale).round() as usize).max(1);
                o.view.size = Some((side(w), side(h)));
            }
        }
        let mut p = o.params(served.default_n, Correction::Ctf).map_err(ApiError::bad)?;
        p.threads = self.threads;
        Ok(p)
    }
}

/// The image size a camera reports.
fn size_of(camera: &Value) -> (usize, usize) {
    let s = |i: usize| camera["size"][i].as_u64().unwrap_or(0) as usize;
    (s(0), s(1))
}
