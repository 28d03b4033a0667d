//! Recognising a DICOM file's layout (preamble, `DICM`, a bare meta group
//! or data set) and opening it with dicom-object, supplying what the file
//! lacks.

use super::lengths::{check_lengths, short_length, Encoding, Start};
use super::syntax::{check_syntax, NATIVE};
use crate::volume::io::LoadError;
use dicom_dictionary_std::tags;
use dicom_object::file::ReadPreamble;
use dicom_object::{DefaultDicomObject, InMemDicomObject, OpenFileOptions};
use std::io::Read;
use std::path::Path;

/// How a DICOM file begins.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(in crate::volume) enum Layout {
    /// 128-byte preamble, `DICM`, file meta group (the standard).
    Preamble,
    /// `DICM` at byte 0.
    Magic,
    /// The file meta group (0002) at byte 0, no preamble nor `DICM`.
    Meta,
    /// A bare data set (group 0008 first), Implicit VR Little Endian.
    BareImplicit,
    /// A bare data set, Explicit VR Little Endian.
    BareExplicit,
}

/// The layout of a DICOM file, or `None` for any other file.
pub(in crate::volume) fn sniff(path: &Path) -> Option<Layout> {
    let mut head = Vec::with_capacity(132);
    std::fs::File::open(path).ok()?.take(132).read_to_end(&mut head).ok()?;
    if head.len() >= 132 && &head[128..132] == b"DICM" {
        return Some(Layout::Preamble);
    }
    if head.starts_with(b"DICM") {
        return Some(Layout::Magic);
    }
    let [g0, g1, e0, e1, v0, v1, ..] = head[..] else { return None };
    let (group, elem) = (u16::from_le_bytes([g0, g1]), u16::from_le_bytes([e0, e1]));
    let vr = [v0, v1];
    // A meta group begins with (0002,0000) UL, (0002,0001) OB or, where
    // the writer left those out, (0002,0002) UI.
    if group == 0x0002 && elem <= 0x0002 && matches!(&vr, b"UL" | b"OB" | b"UI") {
        return Some(Layout::Meta);
    }
    // A bare data set begins with a low element of group 0008 (0008,0005
    // Specific Character Set, 0008,0008 Image Type, ...).
    if group == 0x0008 && elem <= 0x0020 {
        let explicit = vr.iter().all(u8::is_ascii_uppercase);
        return Some(if explicit { Layout::BareExplicit } else { Layout::BareImplicit });
    }
    None
}

/// An error's message and its causes on one line (dicom-rs' errors chain
/// their causes; some are multi-line, only the first line of each is kept).
pub(super) fn chain(e: &dyn std::error::Error) -> String {
    let mut parts = vec![];
    let mut cur = Some(e);
    while let Some(err) = cur {
        let line = err.to_string().lines().next().unwrap_or("").trim().to_owned();
        if !line.is_empty() && !parts.iter().any(|p: &String| p.contains(&line)) {
            parts.push(line);
        }
        cur = err.source();
    }
    parts.join(": ")
}

/// Opens a DICOM file; `header_only` stops before the pixel data.
pub(super) fn open(path: &Path, header_only: bool) -> Result<DefaultDicomObject, LoadError> {
    let bad = |e: &dyn std::error::Error| LoadError::new(path, format!("not a readable DICOM file: {}", chain(e)));
    let layout =
        sniff(path).ok_or_else(|| LoadError::new(path, "not a DICOM file ('DICM' or a DICOM header missing)"))?;
    let mut options = OpenFileOptions::new();
    if header_only {
        options = options.read_until(tags::PIXEL_DATA);
    }
    let file = || crate::input::open_regular(path).map_err(|e| LoadError::io(path, "cannot read", e));
    let meta_at = match layout {
        Layout::Preamble => 132,
        Layout::Magic => 4,
        Layout::Meta => 0,
        Layout::BareImplicit | Layout::BareExplicit => u64::MAX,
    };
    let meta =
        if meta_at == u64::MAX { MetaScan { syntax: None, missing_length: None } } else { scan_meta(path, meta_at) };
    // A syntax ocray refuses is named before dicom-object misreads the data
    // set in it.
    if let Some(ts) = &meta.syntax {
        check_syntax(path, ts)?;
    }
    // Every element length is checked before dicom-rs allocates it, in
    // both passes (the file may have changed between them).
    let (start, encoding) = match layout {
        Layout::BareImplicit => (Start::Bare, Encoding::Implicit),
        Layout::BareExplicit => (Start::Bare, Encoding::Explicit),
        _ => {
            let encoding = match meta.syntax.as_deref() {
                Some(ts) if ts == NATIVE[0] => Encoding::Implicit,
                Some(ts) if ts == NATIVE[2] => Encoding::Deflated,
                _ => Encoding::Explicit,
            };
            (Start::Meta { at: meta_at, group_length: meta.missing_length }, encoding)
        }
    };
    check_lengths(path, start, encoding)?;
    match layout {
        // The standard case: dicom-object reads the file itself.
        Layout::Preamble | Layout::Magic if meta.missing_length.is_none() => {
            let preamble = if layout == Layout::Preamble { ReadPreamble::Always } else { ReadPreamble::Never };
            options.read_preamble(preamble).open_file(path).map_err(|e| bad(&e))
        }
        // dicom-object wants `DICM` and then the group length (0002,0000)
        // first: supply what the file lacks.
        Layout::Preamble | Layout::Magic | Layout::Meta => {
            let mut prefix = b"DICM".to_vec();
            if let Some(len) = meta.missing_length {
                prefix.extend([0x02, 0x00, 0x00, 0x00, b'U', b'L', 4, 0]);
                prefix.extend(len.to_le_bytes());
            }
            let mut f = std::io::BufReader::new(file()?);
            std::io::copy(&mut (&mut f).take(meta_at), &mut std::io::sink())
                .map_err(|e| LoadError::io(path, "cannot read", e))?;
            options.read_preamble(ReadPreamble::Never).from_reader(prefix.as_slice().chain(f)).map_err(|e| bad(&e))
        }
        Layout::BareImplicit | Layout::BareExplicit => {
            let ts = if layout == Layout::BareImplicit { NATIVE[0] } else { NATIVE[1] };
            let registry = dicom_transfer_syntax_registry::TransferSyntaxRegistry;
            let syntax = dicom_encoding::transfer_syntax::TransferSyntaxIndex::get(&registry, ts)
                .ok_or_else(|| LoadError::new(path, format!("transfer syntax {ts} missing")))?;
            let obj = InMemDicomObject::read_dataset_with_ts(std::io::BufReader::new(file()?), syntax)
                .map_err(|e| bad(&e))?;
            // A file meta table so that the decoders know the syntax; the
            // SOP UIDs come from the data set where it has them.
            let meta = dicom_object::FileMetaTableBuilder::new()
                .transfer_syntax(ts)
                .media_storage_sop_class_uid("1.2.840.10008.5.1.4.1.1.7")
                .media_storage_sop_instance_uid("1.2.3");
            obj.with_meta(meta).map_err(|e| bad(&e))
        }
    }
}

/// What a file's meta group says, read from the elements' own headers:
/// its transfer syntax, and its byte length where it lacks the group length
/// (0002,0000) (some writers leave it out; dicom-object needs it).
struct MetaScan {
    syntax: Option<String>,
    missing_length: Option<u32>,
}

fn scan_meta(path: &Path, at: u64) -> MetaScan {
    let mut scan = MetaScan { syntax: None, missing_length: None };
    let mut head = Vec::new();
    let Ok(mut f) = std::fs::File::open(path) else { return scan };
    if std::io::copy(&mut (&mut f).take(at), &mut std::io::sink()).is_err()
        || f.take(1 << 16).read_to_end(&mut head).is_err()
    {
        return scan;
    }
    let (mut pos, mut total, mut has_length) = (0usize, 0usize, false);
    while let Some(h) = head.get(pos..pos + 8) {
        let (group, elem) = (u16::from_le_bytes([h[0], h[1]]), u16::from_le_bytes([h[2], h[3]]));
        if group != 0x0002 {
            break;
        }
        has_length |= elem == 0x0000 && pos == 0;
        // Explicit VR Little Endian, always, in the meta group; the header
        // sizes as dicom-object reads them, so that the group length
        // supplied adds up as it counts.
        let vr = dicom_core::VR::from_binary([h[4], h[5]]).unwrap_or(dicom_core::VR::UN);
        let (header, len) = if !short_length(vr) {
            let Some(l) = head.get(pos + 8..pos + 12) else { break };
            (12, u32::from_le_bytes([l[0], l[1], l[2], l[3]]) as usize)
        } else {
            (8, u16::from_le_bytes([h[6], h[7]]) as usize)
        };
        if elem == 0x0010 {
            if let Some(v) = head.get(pos + header..pos + header + len) {
                scan.syntax = Some(String::from_utf8_lossy(v).trim_matches(|c: char| c == ' ' || c == '\0').to_owned());
            }
        }
        pos = pos.saturating_add(header + len);
        total = total.saturating_add(header + len);
    }
    if !has_length && total > 0 {
        scan.missing_length = u32::try_from(total).ok();
    }
    scan
}
