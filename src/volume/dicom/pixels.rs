//! Decoding the pixel data, frame by frame, straight into the volume's
//! typed array: uncompressed data as stored, RLE checked before dicom-rs
//! decodes it, the other compressed syntaxes through dicom-pixeldata.

use super::header::{Header, Slice};
use super::open::{chain, open};
use super::syntax::{syntax_name, NATIVE, RLE};
use crate::volume::io::{LoadError, Select};
use crate::volume::Voxels;
use dicom_core::value::{PrimitiveValue, Value as DicomValue};
use dicom_dictionary_std::tags;
use dicom_object::DefaultDicomObject;
use dicom_pixeldata::PixelDecoder;
use std::borrow::Cow;
use std::path::Path;

/// The typed output array.
enum Out {
    U8(Vec<u8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
}

/// Decodes the voxels `sel` selects of the slices (in volume order) into
/// one typed array, file by file; a file holding none of them is not read.
pub(super) fn read_pixels(path: &Path, headers: &[Header], slices: &[Slice], sel: Select) -> Result<Voxels, LoadError> {
    let h0 = &headers[0];
    let per = h0.rows * h0.cols;
    let n = per.checked_mul(slices.len()).ok_or_else(|| LoadError::new(path, "too many voxels"))?;
    let n = sel.count(n);
    let size = if h0.bits == 8 && !h0.signed { 1 } else { 2 };
    crate::input::check_memory((n as u64).saturating_mul(size), &format!("the volume ({n} voxels)"))
        .map_err(|m| LoadError::memory(path, m))?;
    let alloc = |what: &str| LoadError::memory(path, format!("cannot reserve {n} voxels ({what})"));
    let mut out = match (h0.bits, h0.signed) {
        (8, false) => Out::U8(try_zeroed(n).ok_or_else(|| alloc("u8"))?),
        // Signed 8-bit widens to i16 (ocray has no i8 voxels).
        (_, true) => Out::I16(try_zeroed(n).ok_or_else(|| alloc("i16"))?),
        _ => Out::U16(try_zeroed(n).ok_or_else(|| alloc("u16"))?),
    };
    // Where each file's frames go: the slice's part of the selection and
    // where its kept voxels start in the output.
    let mut slots: Vec<Vec<(usize, Select, usize)>> = vec![vec![]; headers.len()];
    for (k, s) in slices.iter().enumerate() {
        let part = sel.starting_at(k * per);
        if part.count(per) > 0 {
            slots[s.file].push((s.frame, part, sel.count(k * per)));
        }
    }
    for (h, frames) in headers.iter().zip(&slots) {
        if frames.is_empty() {
            continue;
        }
        let obj = open(&h.path, false).map_err(|e| {
            LoadError::new(
                &h.path,
                format!("truncated or corrupt DICOM file: cannot read the pixel data (7FE0,0010): {}", e.message()),
            )
        })?;
        let frame_bytes = per * h.bits as usize / 8;
        let sample = h.bits as usize / 8;
        for &(frame, part, mut at) in frames {
            let bytes = frame_data(&obj, h, frame, frame_bytes)?;
            for run in part.runs(0, per) {
                let len = run.len();
                convert(&bytes[run.start * sample..run.end * sample], h, &mut out, at..at + len);
                at += len;
            }
        }
    }
    Ok(match out {
        Out::U8(v) => Voxels::U8(v),
        Out::U16(v) => Voxels::U16(v),
        Out::I16(v) => Voxels::I16(v),
    })
}

thread_local! {
    /// Set while [`quietly`] runs a decoder on this thread.
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs a third-party decoder, its panic turned into `Err` with the panic's
/// message (first line). The panic hook stays silent for it: its report
/// (several lines, a backtrace where asked for) would break the one-line
/// error, and under the fuzzer, whose hook aborts, would end a run on a
/// panic ocray handles. Any other panic reaches the hook as before.
fn quietly<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                prev(info)
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    result.map_err(|payload| {
        let text = match (payload.downcast_ref::<&str>(), payload.downcast_ref::<String>()) {
            (Some(s), _) => s.to_string(),
            (_, Some(s)) => s.clone(),
            _ => "a panic".to_string(),
        };
        text.lines().next().unwrap_or("").to_string()
    })
}

fn try_zeroed<T: Clone + Default>(n: usize) -> Option<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).ok()?;
    v.resize(n, T::default());
    Some(v)
}

/// One frame's pixel bytes, little-endian (a copy only where the data set
/// holds 16-bit words or the frame was compressed).
fn frame_data<'a>(
    obj: &'a DefaultDicomObject,
    h: &Header,
    frame: usize,
    frame_bytes: usize,
) -> Result<Cow<'a, [u8]>, LoadError> {
    let err = |msg: String| LoadError::new(&h.path, msg);
    let elem = obj
        .element_opt(tags::PIXEL_DATA)
        .ok()
        .flatten()
        .ok_or_else(|| err("DICOM file without pixel data (7FE0,0010)".into()))?;
    let need = frame_bytes.saturating_mul(h.frames);
    let short = |have: usize| {
        err(format!(
            "truncated or corrupt DICOM file: pixel data (7FE0,0010) holds {have} bytes, but {} frame(s) of {}x{} pixels of {} bits need {need}",
            h.frames, h.cols, h.rows, h.bits
        ))
    };
    let (start, end) = (frame * frame_bytes, (frame + 1) * frame_bytes);
    if NATIVE.contains(&h.syntax.as_str()) {
        return match elem.value() {
            DicomValue::Primitive(PrimitiveValue::U8(b)) if b.len() >= need => Ok(Cow::Borrowed(&b[start..end])),
            DicomValue::Primitive(PrimitiveValue::U8(b)) => Err(short(b.len())),
            DicomValue::Primitive(PrimitiveValue::U16(w)) if w.len() * 2 >= need => {
                let bytes: Vec<u8> = w[start / 2..end.div_ceil(2)].iter().flat_map(|v| v.to_le_bytes()).collect();
                let off = start % 2;
                Ok(Cow::Owned(bytes[off..off + frame_bytes].to_vec()))
            }
            DicomValue::Primitive(PrimitiveValue::U16(w)) => Err(short(w.len() * 2)),
            DicomValue::Primitive(p) => {
                let b = p.to_bytes();
                if b.len() < need {
                    return Err(short(b.len()));
                }
                Ok(Cow::Owned(b[start..end].to_vec()))
            }
            _ => Err(err("pixel data (7FE0,0010) is encapsulated, but the transfer syntax is uncompressed".into())),
        };
    }
    let corrupt =
        |why: String| err(format!("corrupt {} pixel data, frame {}: {why}", syntax_name(&h.syntax), frame + 1));
    if h.syntax == RLE {
        // dicom-rs' RLE decoder indexes without bounds checks: check first.
        let fragment = match elem.value() {
            DicomValue::PixelSequence(seq) => seq.fragments().get(frame).map(|f| f.as_slice()),
            _ => None,
        };
        let fragment = fragment.ok_or_else(|| corrupt(format!("no fragment for it ({} frames)", h.frames)))?;
        check_rle(fragment, h.bits as usize / 8, h.rows * h.cols).map_err(corrupt)?;
    }
    // A decoder's panic on corrupt data (a bug there) becomes an error, not
    // a crash.
    let decoded = quietly(|| obj.decode_pixel_data_frame(frame as u32))
        .map_err(|why| corrupt(format!("the decoder failed ({why})")))?
        .map_err(|e| err(format!("cannot decode frame {} ({}): {}", frame + 1, syntax_name(&h.syntax), chain(&e))))?;
    if decoded.bits_allocated() != h.bits || decoded.samples_per_pixel() != 1 {
        return Err(err(format!(
            "the {} decoder gave {} bits x {} samples, the header says {} x 1",
            syntax_name(&h.syntax),
            decoded.bits_allocated(),
            decoded.samples_per_pixel(),
            h.bits
        )));
    }
    let data = decoded.data();
    if data.len() < frame_bytes {
        return Err(err(format!(
            "frame {} decodes to {} bytes, {}x{} pixels of {} bits need {frame_bytes}",
            frame + 1,
            data.len(),
            h.cols,
            h.rows,
            h.bits
        )));
    }
    Ok(Cow::Owned(data[..frame_bytes].to_vec()))
}

/// Checks an RLE Lossless fragment's header and that each of its
/// `segments` PackBits segments decodes to at least `pixels` bytes.
fn check_rle(fragment: &[u8], segments: usize, pixels: usize) -> Result<(), String> {
    let word = |i: usize| fragment.get(i * 4..i * 4 + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    let n = word(0).ok_or("shorter than its 64-byte header")?;
    if fragment.len() < 64 {
        return Err("shorter than its 64-byte header".into());
    }
    if n != segments {
        return Err(format!("{n} segments, {segments} expected"));
    }
    let mut offsets: Vec<usize> = (1..=n).map(|i| word(i).unwrap_or(usize::MAX)).collect();
    offsets.push(fragment.len());
    for (i, w) in offsets.windows(2).enumerate() {
        let seg = fragment.get(w[0]..w[1]).ok_or_else(|| format!("segment {} lies outside the fragment", i + 1))?;
        // PackBits: n < 128 copies n + 1 bytes, n > 128 repeats one byte
        // 257 - n times, 128 is padding.
        let (mut at, mut out) = (0, 0);
        while at < seg.len() && out < pixels {
            let c = seg[at] as usize;
            at += match c {
                0..=127 => {
                    out += c + 1;
                    c + 2
                }
                128 => 1,
                _ => {
                    out += 257 - c;
                    2
                }
            };
        }
        if out < pixels || at > seg.len() {
            return Err(format!("segment {} is truncated", i + 1));
        }
    }
    Ok(())
}

/// Converts one frame's little-endian samples into `out[dst]`, keeping the
/// BitsStored low bits (sign-extended when signed): a 12-bit image in 16
/// may carry overlay bits above.
fn convert(bytes: &[u8], h: &Header, out: &mut Out, dst: std::ops::Range<usize>) {
    let shift = 32 - h.stored as u32;
    let signed = |raw: u32| (((raw << shift) as i32) >> shift) as i16;
    let unsigned = |raw: u32| ((raw << shift) >> shift) as u16;
    match (out, h.bits) {
        (Out::U8(v), _) => v[dst].iter_mut().zip(bytes).for_each(|(o, b)| *o = unsigned(*b as u32) as u8),
        (Out::I16(v), 8) => v[dst].iter_mut().zip(bytes).for_each(|(o, b)| *o = signed(*b as u32)),
        (Out::I16(v), _) => v[dst]
            .iter_mut()
            .zip(bytes.chunks_exact(2))
            .for_each(|(o, c)| *o = signed(u16::from_le_bytes([c[0], c[1]]) as u32)),
        (Out::U16(v), 8) => v[dst].iter_mut().zip(bytes).for_each(|(o, b)| *o = unsigned(*b as u32)),
        (Out::U16(v), _) => v[dst]
            .iter_mut()
            .zip(bytes.chunks_exact(2))
            .for_each(|(o, c)| *o = unsigned(u16::from_le_bytes([c[0], c[1]]) as u32)),
    }
}
