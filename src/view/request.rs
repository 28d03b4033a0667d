//! A viewer request: one JSON object whose keys are a batch manifest job's
//! (the long options of `ocray render`, inner dashes kept), plus `volume`,
//! `format` and `quality`, decoded into the options `ocray render` builds
//! from its command line. A value means what the same value means in a
//! manifest: it is turned into the option's command-line text and read by
//! the command line's own parsers, so that a request and `ocray render`
//! with the same options render the same image.

use crate::options::{parse_rgb, parse_six, parse_size, parse_vec3, RenderOptions, TfOptions, ViewOptions};
use crate::tf::{self, TransferFunction};
use serde_json::{Map, Value};

/// Largest request body, bytes.
pub const MAX_BODY: usize = 1 << 20;
/// Largest image side, pixels.
pub const MAX_SIDE: usize = 4096;
/// Most pixels of one image.
pub const MAX_PIXELS: usize = 16 << 20;
/// Largest N of a request.
pub const MAX_N: usize = 64;
/// Largest encoded frame, bytes (what a client's answer may hold, within
/// its 64 MiB with the body and the pending state).
pub const MAX_FRAME_BYTES: usize = 60 << 20;

/// How a render key takes its value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `true` gives the switch, `false` leaves it out (`rgba`, `png16`).
    Flag,
    /// One value: a string, a number, or `true`/`false` for on/off.
    One,
    /// A value that is a list itself (`view-dir`, `size`, `crop`, ...):
    /// a list of numbers, or its command-line text.
    List,
    /// Clip planes: one plane (six numbers, or its text) or a list of them.
    Planes,
    /// An inline TF: a SPEC JSON object or a ParaView preset (or a list of
    /// presets, as ParaView exports them).
    Tf,
}

/// The render keys a request takes, by long name, and how.
pub const RENDER_KEYS: [(&str, Kind); 33] = [
    ("tf", Kind::Tf),
    ("tf-preset", Kind::One),
    ("tf-name", Kind::One),
    ("tf-rescale", Kind::One),
    ("window", Kind::One),
    ("level", Kind::One),
    ("oversample", Kind::One),
    ("correction", Kind::One),
    ("shading", Kind::One),
    ("ert", Kind::One),
    ("skipping", Kind::One),
    ("view", Kind::One),
    ("view-dir", Kind::List),
    ("azimuth", Kind::One),
    ("elevation", Kind::One),
    ("up", Kind::List),
    ("size", Kind::List),
    ("pixel-spacing", Kind::One),
    ("opacity-unit-distance", Kind::One),
    ("projection", Kind::One),
    ("fov", Kind::One),
    ("eye", Kind::List),
    ("look-at", Kind::List),
    ("crop", Kind::List),
    ("crop-ras", Kind::List),
    ("clip", Kind::Planes),
    ("slab", Kind::One),
    ("blend", Kind::One),
    ("background", Kind::List),
    ("lo", Kind::One),
    ("hi", Kind::One),
    ("rgba", Kind::Flag),
    ("png16", Kind::Flag),
];

/// `render`'s options that belong to the server, not to a request.
pub const SERVER_KEYS: [&str; 17] = [
    "backend",
    "gpu-mode",
    "gpu-memory",
    "gpu-tables",
    "gpu-workgroup",
    "validate",
    "no-pipeline-cache",
    "threads",
    "device",
    "profile",
    "trace",
    "json",
    "quiet",
    "cluster",
    "broadcast-volume",
    "tile",
    "repeat",
];

/// `render`'s options that say how to load a volume: the server loaded its
/// volumes before it served anything.
pub const LOAD_KEYS: [&str; 9] =
    ["dims", "dtype", "endian", "header", "spacing", "allow-external-data", "frame", "series", "allow-uneven"];

/// The image format of an answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// PNG, byte-identical to `ocray render`'s file.
    Png,
    /// Baseline JPEG (RGB over the background).
    Jpeg,
    /// NumPy `.npy`, float32 `(height, width, 4)` as `ocray render` writes.
    Npy,
}

impl Format {
    /// The name in requests and answers.
    pub fn name(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Jpeg => "jpeg",
            Format::Npy => "npy",
        }
    }

    /// The answer's `Content-Type`.
    pub fn mime(self) -> &'static str {
        match self {
            Format::Png => "image/png",
            Format::Jpeg => "image/jpeg",
            Format::Npy => "application/octet-stream",
        }
    }
}

/// Which TF a request renders with.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TfChoice {
    /// Preset, window and level, ParaView's name and rescaling (never a
    /// file: `tf` is `None`).
    pub options: TfOptions,
    /// The inline TF's JSON text.
    pub inline: Option<String>,
}

impl TfChoice {
    /// The TF for normalisation `lo, hi`, `default` the preset where none
    /// is chosen and `auto` making the `auto` TF; with the parser's
    /// warnings.
    pub fn resolve(
        &self,
        (lo, hi): (f64, f64),
        default: &str,
        auto: impl FnOnce(&crate::render::Normalise) -> Result<TransferFunction, tf::TfError>,
    ) -> Result<(TransferFunction, Vec<String>), String> {
        let o = &self.options;
        let Some(text) = &self.inline else {
            return o.transfer_function_with(lo, hi, default, auto).map_err(|e| e.to_string());
        };
        if o.tf_preset.is_some() {
            return Err("--tf cannot be combined with --tf-preset".into());
        }
        if o.window.is_some() || o.level.is_some() {
            return Err("--window/--level cannot be combined with --tf or --tf-preset".into());
        }
        let read = tf::TfRead { values: None, name: o.tf_name.clone(), rescale: o.tf_rescale };
        tf::parse_str_with(text, &read, lo, hi).map_err(|e| format!("tf: {e}"))
    }
}

/// A decoded request.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Request {
    /// The volume's id (`None`: the first).
    pub volume: Option<String>,
    /// The answer's format (`None`: PNG, or the WebSocket's choice).
    pub format: Option<Format>,
    /// JPEG quality, 1–100 (`None`: 90, or the WebSocket's choice).
    pub quality: Option<u8>,
    /// The render options, as `ocray render` builds them.
    pub render: RenderOptions,
    /// The TF.
    pub tf: TfChoice,
    /// RGBA PNGs (`--rgba`).
    pub rgba: bool,
    /// 16-bit PNGs (`--png16`).
    pub png16: bool,
}

/// Decodes a request body (at most [`MAX_BODY`] bytes).
pub fn decode(body: &[u8]) -> Result<Request, String> {
    if body.len() > MAX_BODY {
        return Err(format!("the request body is {} bytes; at most {MAX_BODY}", body.len()));
    }
    let v: Value = serde_json::from_slice(body).map_err(|e| format!("not valid JSON: {e}"))?;
    match v {
        Value::Object(m) => decode_map(&m),
        _ => Err("the request must be a JSON object of render keys".into()),
    }
}

/// Decodes a request's keys.
pub fn decode_map(fields: &Map<String, Value>) -> Result<Request, String> {
    let mut r = Request::default();
    let mut ro = RenderOptions::default();
    let mut vo = ViewOptions::default();
    if fields.contains_key("N") && fields.contains_key("oversample") {
        return Err("fields 'N' and 'oversample' name one option: give one".into());
    }
    for (key, v) in fields {
        match key.as_str() {
            "volume" => {
                r.volume = Some(match v {
                    Value::String(s) => s.clone(),
                    Value::Number(n) => n.to_string(),
                    _ => return Err("field 'volume' must be an id from /api/volumes".into()),
                })
            }
            "format" => {
                r.format = Some(match v.as_str() {
                    Some("png") => Format::Png,
                    Some("jpeg") | Some("jpg") => Format::Jpeg,
                    Some("npy") => Format::Npy,
                    _ => return Err(format!("field 'format' = {v}: use \"png\", \"jpeg\" or \"npy\"")),
                })
            }
            "quality" => {
                r.quality = Some(match v.as_u64() {
                    Some(q @ 1..=100) => q as u8,
                    _ => return Err(format!("field 'quality' = {v}: a whole number from 1 to 100")),
                })
            }
            _ => field(key, v, &mut r, &mut ro, &mut vo)?,
        }
    }
    ro.view = vo;
    r.render = ro;
    Ok(r)
}

/// Reads one render key into the options.
fn field(key: &str, v: &Value, r: &mut Request, ro: &mut RenderOptions, vo: &mut ViewOptions) -> Result<(), String> {
    let long = if key == "N" { "oversample" } else { key };
    let Some(&(_, kind)) = RENDER_KEYS.iter().find(|(k, _)| *k == long) else {
        return Err(refusal(key));
    };
    match kind {
        Kind::Flag => {
            let on = v.as_bool().ok_or_else(|| format!("field '{key}' takes true or false"))?;
            match long {
                "rgba" => r.rgba = on,
                _ => r.png16 = on,
            }
            return Ok(());
        }
        Kind::Tf => {
            if !(v.is_object() || v.is_array()) {
                return Err(
                    "field 'tf' must be an inline TF object (SPEC JSON or a ParaView preset), not a file name".into()
                );
            }
            r.tf.inline = Some(v.to_string());
            return Ok(());
        }
        Kind::Planes => {
            ro.clip = planes(key, v)?;
            return Ok(());
        }
        Kind::One | Kind::List => {}
    }
    let text = if kind == Kind::List { list_text(key, v)? } else { one_text(key, v)? };
    let t = text.as_str();
    let num = |name: &str| -> Result<f64, String> {
        t.trim().parse::<f64>().map_err(|_| format!("field '{name}' = '{t}': expected a number"))
    };
    let onoff = |name: &str| -> Result<bool, String> {
        match t {
            "on" => Ok(true),
            "off" => Ok(false),
            _ => Err(format!("field '{name}' = '{t}': expected on or off (or true or false)")),
        }
    };
    let tfo = &mut r.tf.options;
    match long {
        "tf-preset" => tfo.tf_preset = Some(text),
        "tf-name" => tfo.tf_name = Some(text),
        "tf-rescale" => tfo.tf_rescale = Some(onoff(key)?),
        "window" => tfo.window = Some(num(key)?),
        "level" => tfo.level = Some(num(key)?),
        "oversample" => {
            let n: usize = t.trim().parse().map_err(|_| format!("field '{key}' = '{t}': expected a whole number"))?;
            if n > MAX_N {
                return Err(format!("field '{key}' = {n}: at most {MAX_N} in a request"));
            }
            ro.oversample = Some(n);
        }
        "correction" => ro.correction = Some(text),
        "shading" => ro.shading = onoff(key)?,
        "ert" => ro.ert = onoff(key)?,
        "skipping" => ro.skipping = onoff(key)?,
        "view" => vo.view = Some(text),
        "view-dir" => vo.view_dir = Some(parse_vec3("--view-dir", t)?),
        "azimuth" => vo.azimuth = Some(num(key)?),
        "elevation" => vo.elevation = Some(num(key)?),
        "up" => vo.up = Some(parse_vec3("--up", t)?),
        "size" => {
            let (w, h) = parse_size(t)?;
            check_size(w, h)?;
            vo.size = Some((w, h));
        }
        "pixel-spacing" => vo.pixel_spacing = Some(num(key)?),
        "opacity-unit-distance" => vo.opacity_unit_distance = Some(num(key)?),
        "projection" => vo.projection = Some(text),
        "fov" => vo.fov = Some(num(key)?),
        "eye" => vo.eye = Some(parse_vec3("--eye", t)?),
        "look-at" => vo.look_at = Some(parse_vec3("--look-at", t)?),
        "crop" => ro.crop = Some(parse_six("--crop", "X0,X1,Y0,Y1,Z0,Z1", t)?),
        "crop-ras" => ro.crop_ras = Some(parse_six("--crop-ras", "R0,R1,A0,A1,S0,S1", t)?),
        "slab" => ro.slab = Some(num(key)?),
        "blend" => ro.blend = Some(text),
        "background" => ro.background = parse_rgb(t)?,
        "lo" => ro.lo = Some(num(key)?),
        "hi" => ro.hi = Some(num(key)?),
        other => return Err(format!("field '{other}' is not read by the server")),
    }
    Ok(())
}

/// Checks an image size against the request limits.
pub fn check_size(w: usize, h: usize) -> Result<(), String> {
    if w > MAX_SIDE || h > MAX_SIDE {
        return Err(format!("an image of {w} × {h} pixels: at most {MAX_SIDE} a side"));
    }
    if w.saturating_mul(h) > MAX_PIXELS {
        return Err(format!("an image of {w} × {h} pixels: at most {MAX_PIXELS} pixels"));
    }
    Ok(())
}

/// Checks a frame's file of `bytes` bytes (a `w × h` image in `format`)
/// against [`MAX_FRAME_BYTES`]: before rendering for `.npy`, whose size is
/// known, after encoding for PNG and JPEG, which compress.
pub fn check_frame_bytes(bytes: usize, (w, h): (usize, usize), format: Format) -> Result<(), String> {
    if bytes > MAX_FRAME_BYTES {
        return Err(format!(
            "an image of {w} × {h} pixels as {} takes {} MiB; at most {} MiB a frame: ask for fewer pixels",
            format.name(),
            bytes >> 20,
            MAX_FRAME_BYTES >> 20
        ));
    }
    Ok(())
}

/// Why a key that is not a render key is refused.
fn refusal(key: &str) -> String {
    if SERVER_KEYS.contains(&key) {
        format!("field '{key}' belongs to the server (ocray view --{key}), not to a request")
    } else if LOAD_KEYS.contains(&key) {
        format!("field '{key}' is a load option: the server loaded its volumes before serving")
    } else if key == "output" {
        "field 'output': a request's answer is its image; it writes no file".into()
    } else if key == "command" {
        "field 'command': a request renders one image as ocray render does".into()
    } else {
        format!("unknown field '{key}' (not an option of ocray render)")
    }
}

/// A one-valued key's command-line text.
fn one_text(key: &str, v: &Value) -> Result<String, String> {
    match v {
        Value::String(s) => Ok(s.clone()),
        Value::Number(n) => Ok(n.to_string()),
        Value::Bool(b) => Ok(if *b { "on" } else { "off" }.into()),
        Value::Array(_) => Err(format!(
            "field '{key}' takes one value: a list would expand a manifest job, and one request is one image"
        )),
        Value::Null | Value::Object(_) => Err(format!("field '{key}' has the wrong type (a string or a number)")),
    }
}

/// A list-valued key's command-line text: its numbers joined with commas.
fn list_text(key: &str, v: &Value) -> Result<String, String> {
    match v {
        Value::Array(items) => {
            let parts = items
                .iter()
                .map(|x| match x {
                    Value::Number(n) => Ok(n.to_string()),
                    Value::String(s) => Ok(s.clone()),
                    Value::Array(_) => Err(format!(
                        "field '{key}' is a list of lists, which would expand a manifest job; one request is one image"
                    )),
                    _ => Err(format!("field '{key}' must be a list of numbers")),
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(parts.join(","))
        }
        other => one_text(key, other),
    }
}

/// The clip planes of `clip`: one plane, or a list of planes.
fn planes(key: &str, v: &Value) -> Result<Vec<[f64; 6]>, String> {
    let each: Vec<&Value> = match v {
        Value::Array(items) if items.iter().all(Value::is_array) => items.iter().collect(),
        other => vec![other],
    };
    each.into_iter()
        .map(|p| {
            if p.as_array().is_some_and(|a| a.iter().any(Value::is_array)) {
                return Err(format!(
                    "field '{key}' is a list of lists of planes, which would expand a manifest job; one request is one image"
                ));
            }
            parse_six("--clip", "PX,PY,PZ,NX,NY,NZ", &list_text(key, p)?)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        decode(text.as_bytes()).expect_err(text)
    }

    #[test]
    fn values_read_as_a_manifest_reads_them() {
        let r = decode(
            br#"{"N": 5, "correction": "classic", "shading": false, "view-dir": [1, 0.6, 2], "up": "0,0,1",
                "clip": [0, 0, 10, 0, 0, 1], "background": [0.1, 0.2, 0.3], "tf-preset": "engine", "format": "jpeg",
                "quality": 70, "rgba": true, "volume": 1, "size": [64, 32]}"#,
        )
        .unwrap();
        assert_eq!(r.render.oversample, Some(5));
        assert!(!r.render.shading && r.rgba && !r.png16);
        assert_eq!(r.render.view.view_dir, Some([1.0, 0.6, 2.0]));
        assert_eq!(r.render.view.up, Some([0.0, 0.0, 1.0]));
        assert_eq!(r.render.clip, vec![[0.0, 0.0, 10.0, 0.0, 0.0, 1.0]]);
        assert_eq!(r.render.view.size, Some((64, 32)));
        assert_eq!((r.format, r.quality, r.volume.as_deref()), (Some(Format::Jpeg), Some(70), Some("1")));
        let two = decode(br#"{"clip": [[0, 0, 10, 0, 0, 1], [1, 2, 3, 1, 0, 0]]}"#).unwrap();
        assert_eq!(two.render.clip.len(), 2);
        assert!(decode(br#"{"clip": []}"#).unwrap().render.clip.is_empty());
    }

    #[test]
    fn bad_requests_name_the_problem() {
        assert!(err("{").contains("not valid JSON"));
        assert!(err("[1]").contains("JSON object"));
        assert!(err(r#"{"colour": 1}"#).contains("unknown field 'colour'"));
        assert!(err(r#"{"backend": "vulkan"}"#).contains("belongs to the server"));
        assert!(err(r#"{"threads": 1}"#).contains("belongs to the server"));
        assert!(err(r#"{"dims": [1, 2, 3]}"#).contains("load option"));
        assert!(err(r#"{"output": "a.png"}"#).contains("writes no file"));
        assert!(err(r#"{"command": "compare"}"#).contains("command"));
        assert!(err(r#"{"N": [1, 2]}"#).contains("one request is one image"));
        assert!(err(r#"{"view-dir": [[1, 0, 0], [0, 1, 0]]}"#).contains("one request is one image"));
        assert!(err(r#"{"clip": [[[1, 2, 3, 0, 0, 1]]]}"#).contains("one request is one image"));
        assert!(err(r#"{"N": 65}"#).contains("at most 64"));
        assert!(err(r#"{"N": 2, "oversample": 3}"#).contains("give one"));
        assert!(err(r#"{"size": [5000, 10]}"#).contains("at most 4096 a side"));
        // 4096 a side is 16 M pixels: the largest image there is.
        assert!(check_size(4096, 4096).is_ok() && check_size(4097, 1).is_err());
        assert!(check_frame_bytes(48 << 20, (4096, 4096), Format::Png).is_ok());
        assert!(check_frame_bytes(256 << 20, (4096, 4096), Format::Npy).unwrap_err().contains("fewer pixels"));
        assert!(err(r#"{"tf": "a.json"}"#).contains("not a file name"));
        assert!(err(r#"{"shading": "maybe"}"#).contains("on or off"));
        assert!(err(r#"{"rgba": "yes"}"#).contains("true or false"));
        assert!(err(r#"{"format": "gif"}"#).contains("format"));
        assert!(err(r#"{"quality": 0}"#).contains("1 to 100"));
        assert!(err(r#"{"view-dir": "1,2"}"#).contains("X,Y,Z"));
        assert!(err(r#"{"fov": null}"#).contains("wrong type"));
    }

    #[test]
    fn an_inline_tf_reads_as_a_file_does() {
        let text = r#"{"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 0.5]]}"#;
        let r = decode(format!(r#"{{"tf": {text}}}"#).as_bytes()).unwrap();
        let (tf, _) = r.tf.resolve((0.0, 1.0), "engine", |_| unreachable!()).unwrap();
        assert_eq!(tf, tf::parse_str(text, 0.0, 1.0).unwrap());
        let clash = decode(format!(r#"{{"tf": {text}, "tf-preset": "engine"}}"#).as_bytes()).unwrap();
        assert!(clash.tf.resolve((0.0, 1.0), "engine", |_| unreachable!()).unwrap_err().contains("--tf-preset"));
    }
}
