//! Image files (SPEC 8): 8-bit PNG (RGB over the background, or RGBA with
//! straight colour) and NumPy `.npy` float32 for exact comparisons; reading
//! `.npy` for the conformance suite's expected images.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::image::{over_background, straight, Image};

/// Why an image could not be written or read; the message names the path.
#[derive(Debug, thiserror::Error)]
pub enum ImageIoError {
    /// The file system refused.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The PNG encoder refused.
    #[error("{}: cannot write PNG: {source}", path.display())]
    Png {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        source: image::ImageError,
    },
    /// The extension names no format this writes.
    #[error("{}: unknown image format {ext}: use .png or .npy", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// The extension quoted with its dot (`'.jpg'`), or `(no extension)`.
        ext: String,
    },
    /// The image cannot be stored as asked (size, pixel count).
    #[error("{}: {problem}", path.display())]
    BadImage {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A `.npy` file this cannot read.
    #[error("{}: not a readable .npy file: {problem}", path.display())]
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// SPEC 8's 8-bit quantisation `floor(255·clamp(c, 0, 1) + 0.5)`, computed
/// in f64 so the rounding is exactly the formula's for every f32 input.
/// NaN gives 0.
pub fn quantize(c: f32) -> u8 {
    if c.is_nan() {
        return 0;
    }
    let c = f64::from(c).clamp(0.0, 1.0);
    // In [0.5, 255.5], so the cast cannot saturate.
    (255.0 * c + 0.5).floor() as u8
}

/// Checks the pixel count against the size, so a malformed image is an
/// error and not a panic or a garbled file.
fn check_size(path: &Path, img: &Image) -> Result<(), ImageIoError> {
    let n = img.width.checked_mul(img.height);
    if n != Some(img.pixels.len()) {
        return Err(ImageIoError::BadImage {
            path: path.to_path_buf(),
            problem: format!("the image holds {} pixels, not {} × {}", img.pixels.len(), img.width, img.height),
        });
    }
    Ok(())
}

/// The 8-bit bytes a PNG of `img` holds: RGB `I + T·background` (`rgba ==
/// false`), or RGBA with straight colour `I / (1 - T)` and alpha `1 - T`
/// (SPEC 8), each channel quantised by [`quantize`]; and the channel count.
pub fn png_bytes(img: &Image, background: [f32; 3], rgba: bool) -> (Vec<u8>, usize) {
    let channels = if rgba { 4 } else { 3 };
    (channel_bytes(img, background, rgba, 1, |c, out: &mut Vec<u8>| out.push(quantize(c))), channels)
}

/// The output channels of every pixel of `img` (RGB over `background`, or
/// straight RGBA), each appended to the bytes by `put` (which appends
/// `bytes_per_channel`). Pixel by pixel into one buffer of the final size:
/// an output image of its own, and a buffer grown by doubling, were fresh
/// pages to fault in for every file.
fn channel_bytes(
    img: &Image,
    background: [f32; 3],
    rgba: bool,
    bytes_per_channel: usize,
    put: impl Fn(f32, &mut Vec<u8>),
) -> Vec<u8> {
    let channels = if rgba { 4 } else { 3 };
    let mut out = Vec::with_capacity(img.pixels.len() * channels * bytes_per_channel);
    for p in &img.pixels {
        let q = if rgba { straight(p) } else { over_background(p, background) };
        for &c in &q[..channels] {
            put(c, &mut out);
        }
    }
    out
}

/// The image's size as a PNG's, or an error naming `path`.
fn png_size(path: &Path, img: &Image) -> Result<(u32, u32), ImageIoError> {
    check_size(path, img)?;
    match (u32::try_from(img.width), u32::try_from(img.height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(ImageIoError::BadImage {
            path: path.to_path_buf(),
            problem: format!("a PNG cannot be {} × {} pixels", img.width, img.height),
        }),
    }
}

/// SPEC 8's quantisation to 16 bits, `floor(65535·clamp(c, 0, 1) + 0.5)`
/// (NaN gives 0).
pub fn quantize16(c: f32) -> u16 {
    if c.is_nan() {
        return 0;
    }
    (65535.0 * f64::from(c).clamp(0.0, 1.0) + 0.5).floor() as u16
}

/// Writes a PNG of [`png_bytes`] (8-bit), or of the same channels at 16
/// bits (`sixteen`, big-endian as PNG stores them); tagged sRGB.
pub fn write_png_depth(
    path: &Path,
    img: &Image,
    background: [f32; 3],
    rgba: bool,
    sixteen: bool,
) -> Result<(), ImageIoError> {
    png_size(path, img)?;
    let file = std::fs::File::create(path).map_err(|source| ImageIoError::Io { path: path.to_path_buf(), source })?;
    let mut out = std::io::BufWriter::new(file);
    encode_png(&mut out, img, background, rgba, sixteen).map_err(|e| match e {
        PngError::Io(source) => ImageIoError::Io { path: path.to_path_buf(), source },
        PngError::Encode(problem) => ImageIoError::BadImage { path: path.to_path_buf(), problem },
    })?;
    out.flush().map_err(|source| ImageIoError::Io { path: path.to_path_buf(), source })
}

/// Why [`encode_png`] failed: the writer, or the encoder.
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    /// The writer failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The image cannot be a PNG (no pixels, too large) or the encoder failed.
    #[error("{0}")]
    Encode(String),
}

/// The PNG [`write_png_depth`] writes, into `out`: the same bytes, so that
/// a PNG served over the network is the file `ocray render` writes.
pub fn encode_png<W: Write>(
    out: W,
    img: &Image,
    background: [f32; 3],
    rgba: bool,
    sixteen: bool,
) -> Result<(), PngError> {
    let (w, h) = match (u32::try_from(img.width), u32::try_from(img.height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 && img.pixels.len() == img.width * img.height => (w, h),
        _ => return Err(PngError::Encode(format!("a PNG cannot be {} × {} pixels", img.width, img.height))),
    };
    let bytes = if sixteen {
        channel_bytes(img, background, rgba, 2, |c, out: &mut Vec<u8>| {
            out.extend_from_slice(&quantize16(c).to_be_bytes())
        })
    } else {
        png_bytes(img, background, rgba).0
    };
    let png_err = |e: png::EncodingError| match e {
        png::EncodingError::IoError(e) => PngError::Io(e),
        other => PngError::Encode(format!("cannot write PNG: {other}")),
    };
    let enc = png_encoder(out, (w, h), rgba, sixteen);
    let mut writer = enc.write_header().map_err(png_err)?;
    writer.write_image_data(&bytes).map_err(png_err)?;
    writer.finish().map_err(png_err)
}

/// A baseline JPEG of the RGB over `background` ([`png_bytes`]' colours)
/// at `quality` (1–100): the viewer's reduced frames while dragging.
pub fn encode_jpeg(img: &Image, background: [f32; 3], quality: u8) -> Result<Vec<u8>, PngError> {
    let (w, h) = match (u32::try_from(img.width), u32::try_from(img.height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 && w <= 65535 && h <= 65535 => (w, h),
        _ => return Err(PngError::Encode(format!("a JPEG cannot be {} × {} pixels", img.width, img.height))),
    };
    let rgb = png_bytes(img, background, false).0;
    let mut out = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality.clamp(1, 100));
    enc.encode(&rgb, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| PngError::Encode(format!("cannot write JPEG: {e}")))?;
    Ok(out)
}

/// A PNG encoder for `w × h` RGB (RGBA where `rgba`) at 8 or 16 bits,
/// tagged sRGB: the one set-up of still and animated PNGs.
fn png_encoder<W: Write>(out: W, (w, h): (u32, u32), rgba: bool, sixteen: bool) -> png::Encoder<'static, W> {
    let mut enc = png::Encoder::new(out, w, h);
    enc.set_color(if rgba { png::ColorType::Rgba } else { png::ColorType::Rgb });
    enc.set_depth(if sixteen { png::BitDepth::Sixteen } else { png::BitDepth::Eight });
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    // fdeflate's fast mode: a one-shot render of the engine (256² px)
    // took 24 ms as a whole process with the default level, 18-20 ms with
    // this, for PNGs 5-25 % larger (the encoding took as long as the render).
    enc.set_compression(png::Compression::Fast);
    enc
}

/// Writes an 8-bit PNG of [`png_bytes`], tagged sRGB.
pub fn write_png(path: &Path, img: &Image, background: [f32; 3], rgba: bool) -> Result<(), ImageIoError> {
    write_png_depth(path, img, background, rgba, false)
}

/// Writes an animated PNG (APNG) of `frames`, each the [`png_bytes`] of a
/// `width × height` image (RGBA where `rgba`), shown `delay_ms`
/// milliseconds, looping forever: each frame decodes to exactly the pixels
/// [`write_png`] writes for its image.
pub fn write_apng(
    path: &Path,
    (width, height): (usize, usize),
    rgba: bool,
    frames: &[Vec<u8>],
    delay_ms: u16,
) -> Result<(), ImageIoError> {
    let bad = |problem: String| ImageIoError::BadImage { path: path.to_path_buf(), problem };
    let (w, h) = match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => (w, h),
        _ => return Err(bad(format!("a PNG cannot be {width} × {height} pixels"))),
    };
    let frame_bytes = width * height * if rgba { 4 } else { 3 };
    if frames.is_empty() || frames.iter().any(|f| f.len() != frame_bytes) {
        return Err(bad("an animation needs one or more frames, all of one size".into()));
    }
    let count = u32::try_from(frames.len()).map_err(|_| bad("too many frames".into()))?;
    let png_err = |e: png::EncodingError| bad(format!("cannot write APNG: {e}"));
    let file = std::fs::File::create(path).map_err(|source| ImageIoError::Io { path: path.to_path_buf(), source })?;
    let mut enc = png_encoder(std::io::BufWriter::new(file), (w, h), rgba, false);
    enc.set_animated(count, 0).map_err(png_err)?;
    enc.set_frame_delay(delay_ms, 1000).map_err(png_err)?;
    let mut writer = enc.write_header().map_err(png_err)?;
    for f in frames {
        writer.write_image_data(f).map_err(png_err)?;
    }
    writer.finish().map_err(png_err)
}

/// The `.npy` header (magic, version 1.0, length, dict padded with spaces
/// and a newline so the data starts on a 64-byte boundary, as NumPy writes).
fn npy_header(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    // 10 bytes of magic, version and length before the dict.
    let total = (10 + dict.len() + 1).div_ceil(64) * 64;
    while 10 + dict.len() + 1 < total {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    // A shape of three numbers keeps the dict far below u16::MAX.
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Writes NumPy `.npy` (v1.0, `<f4`, C order) of shape `(height, width, 4)`:
/// colour `I + T·background` and alpha `1 - T`, unclamped (SPEC 8).
pub fn write_npy(path: &Path, img: &Image, background: [f32; 3]) -> Result<(), ImageIoError> {
    check_size(path, img)?;
    std::fs::write(path, npy_bytes(img, background))
        .map_err(|source| ImageIoError::Io { path: path.to_path_buf(), source })
}

/// The bytes of the `.npy` file [`write_npy`] writes.
pub fn npy_bytes(img: &Image, background: [f32; 3]) -> Vec<u8> {
    let mut bytes = npy_header(&[img.height, img.width, 4]);
    bytes.reserve(img.pixels.len() * 16);
    for p in &img.pixels {
        for c in over_background(p, background) {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    bytes
}

/// Reads a NumPy `.npy` file of little-endian `<f4` or `<f8` (converted to
/// f32), C order, header version 1, 2 or 3: its shape and its values. Only
/// a regular file is read (a FIFO would block, a device never end).
pub fn read_npy(path: &Path) -> Result<(Vec<usize>, Vec<f32>), ImageIoError> {
    read_npy_capped(path, u64::MAX)
}

/// [`read_npy`] of a file of at most `max` bytes (an expected image whose
/// size the caller knows), refused unread beyond it.
pub fn read_npy_capped(path: &Path, max: u64) -> Result<(Vec<usize>, Vec<f32>), ImageIoError> {
    let bytes =
        crate::input::read_capped(path, max).map_err(|source| ImageIoError::Io { path: path.to_path_buf(), source })?;
    parse_npy(&bytes).map_err(|problem| ImageIoError::Npy { path: path.to_path_buf(), problem })
}

/// Element types `read_npy` accepts.
#[derive(Clone, Copy)]
enum Dtype {
    F4,
    F8,
}

/// Parses `.npy` bytes.
fn parse_npy(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f32>), String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("no NumPy magic at the start".into());
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (header_len, start): (usize, usize) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated header".into());
            }
            let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(n).map_err(|_| "header too long")?, 12)
        }
        _ => return Err(format!("format version {major}.{minor} (this reads 1, 2 and 3)")),
    };
    let end = start.checked_add(header_len).filter(|&e| e <= bytes.len()).ok_or("truncated header")?;
    // Versions 1 and 2 are latin-1, 3 UTF-8; the keys and values read here
    // are ASCII either way.
    let header = std::str::from_utf8(&bytes[start..end]).map_err(|_| "the header is not text")?;
    let dict = parse_dict(header)?;

    let mut descr = None;
    let mut fortran = None;
    let mut shape = None;
    for (key, value) in dict {
        match (key.as_str(), value) {
            ("descr", Lit::Str(d)) => descr = Some(d),
            ("fortran_order", Lit::Bool(b)) => fortran = Some(b),
            ("shape", Lit::Tuple(t)) => shape = Some(t),
            (k @ ("descr" | "fortran_order" | "shape"), _) => return Err(format!("'{k}' has the wrong type")),
            _ => {}
        }
    }
    let descr = descr.ok_or("the header has no 'descr'")?;
    let shape = shape.ok_or("the header has no 'shape'")?;
    if fortran.ok_or("the header has no 'fortran_order'")? {
        return Err("Fortran-order arrays are not supported (save in C order)".into());
    }
    let dtype = match descr.as_str() {
        "<f4" => Dtype::F4,
        "<f8" => Dtype::F8,
        other => return Err(format!("dtype '{other}' (this reads '<f4' and '<f8')")),
    };
    let count = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d)).ok_or("the shape overflows")?;
    let size = match dtype {
        Dtype::F4 => 4,
        Dtype::F8 => 8,
    };
    let data = &bytes[end..];
    if count.checked_mul(size) != Some(data.len()) {
        return Err(format!(
            "shape {shape:?} needs {count} values of {size} bytes, the file holds {} bytes of data",
            data.len()
        ));
    }
    let values = match dtype {
        Dtype::F4 => data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect(),
        Dtype::F8 => data
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32)
            .collect(),
    };
    Ok((shape, values))
}

/// The Python literals an `.npy` header dict holds.
enum Lit {
    Str(String),
    Bool(bool),
    Tuple(Vec<usize>),
}

/// Parses the header's Python dict literal: string keys; string, `True` /
/// `False` or tuple-of-integers values; trailing commas allowed.
fn parse_dict(text: &str) -> Result<Vec<(String, Lit)>, String> {
    let mut p = Cursor { s: text.trim().as_bytes(), i: 0 };
    p.expect(b'{')?;
    let mut out = Vec::new();
    loop {
        p.skip_ws();
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        p.skip_ws();
        p.expect(b':')?;
        p.skip_ws();
        let value = match p.peek() {
            Some(b'\'' | b'"') => Lit::Str(p.string()?),
            Some(b'(') => Lit::Tuple(p.tuple()?),
            _ => {
                let word = p.word();
                match word.as_str() {
                    "True" => Lit::Bool(true),
                    "False" => Lit::Bool(false),
                    other => return Err(format!("unexpected '{other}' in the header")),
                }
            }
        };
        out.push((key, value));
        p.skip_ws();
        if !p.eat(b',') {
            p.skip_ws();
            p.expect(b'}')?;
            break;
        }
    }
    Ok(out)
}

/// A byte cursor over the header text.
struct Cursor<'a> {
    s: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    fn skip_ws(&mut self) {
        while self.peek().is_some_and(|c| c.is_ascii_whitespace()) {
            self.i += 1;
        }
    }
    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }
    fn expect(&mut self, c: u8) -> Result<(), String> {
        if self.eat(c) {
            Ok(())
        } else {
            Err(format!("malformed header: expected '{}' at byte {}", c as char, self.i))
        }
    }
    /// A quoted string without escapes (none occur in NumPy's keys or dtypes).
    fn string(&mut self) -> Result<String, String> {
        let quote = match self.peek() {
            Some(q @ (b'\'' | b'"')) => q,
            _ => return Err(format!("malformed header: expected a string at byte {}", self.i)),
        };
        self.i += 1;
        let from = self.i;
        while self.peek().is_some_and(|c| c != quote) {
            self.i += 1;
        }
        let text = String::from_utf8_lossy(&self.s[from..self.i]).into_owned();
        self.expect(quote)?;
        Ok(text)
    }
    fn word(&mut self) -> String {
        let from = self.i;
        while self.peek().is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_') {
            self.i += 1;
        }
        String::from_utf8_lossy(&self.s[from..self.i]).into_owned()
    }
    /// `()`, `(3,)`, `(2, 3)` and the like.
    fn tuple(&mut self) -> Result<Vec<usize>, String> {
        self.expect(b'(')?;
        let mut dims = Vec::new();
        loop {
            self.skip_ws();
            if self.eat(b')') {
                return Ok(dims);
            }
            let word = self.word();
            // NumPy on some platforms wrote `3L`.
            let digits = word.strip_suffix('L').unwrap_or(&word);
            dims.push(digits.parse().map_err(|_| format!("bad shape entry '{word}'"))?);
            self.skip_ws();
            if !self.eat(b',') {
                self.skip_ws();
                self.expect(b')')?;
                return Ok(dims);
            }
        }
    }
}

/// Writes `.png` (see [`write_png`]) or `.npy` (see [`write_npy`]; `rgba`
/// does not apply) by the file's extension, case-insensitively.
pub fn write_image(path: &Path, img: &Image, background: [f32; 3], rgba: bool) -> Result<(), ImageIoError> {
    write_image_depth(path, img, background, rgba, false)
}

/// [`write_image`], PNGs at 16 bits where `png16`.
pub fn write_image_depth(
    path: &Path,
    img: &Image,
    background: [f32; 3],
    rgba: bool,
    png16: bool,
) -> Result<(), ImageIoError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => write_png_depth(path, img, background, rgba, png16),
        Some("npy") => write_npy(path, img, background),
        _ => Err(ImageIoError::UnknownFormat {
            path: path.to_path_buf(),
            ext: match path.extension() {
                Some(e) => format!("'.{}'", e.to_string_lossy()),
                None => "(no extension)".into(),
            },
        }),
    }
}
