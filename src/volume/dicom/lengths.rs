//! A walk over every element header of a DICOM file, made before dicom-rs
//! parses it, that checks each defined length against the bytes there are.
//!
//! dicom-rs (dicom-parser and dicom-object 0.10) allocates and zero-fills
//! an element's claimed length before it reads the value, so a corrupt
//! length (a flipped bit, a hostile header) costs up to 4 GiB of memory per
//! element whatever the file's size. The walk reads only the headers and
//! seeks over the values, with no allocation that depends on the input:
//! the file meta group (always Explicit VR Little Endian), then the data
//! set in its transfer syntax's form (explicit or implicit VR little
//! endian; a deflated data set is inflated as it is walked, since dicom-rs
//! inflates it without bound), sequences and items of defined and
//! undefined length, nested, and encapsulated pixel data fragments. A
//! length longer than what is left in the file, or in its enclosing item
//! or sequence, refuses the file, naming the element, the claim and what
//! is there.
//!
//! The walk follows the structure dicom-rs reads (`DataSetReader` and
//! `FileMetaTable::read_from`): where dicom-rs would stop with an error of
//! its own before it reads any further value, the walk stops too and
//! leaves the error to dicom-rs. Where dicom-rs would lose its place (a
//! binary value whose length is not a whole number of values: it reads the
//! whole values only, and its next header from the bytes left over) the
//! file is refused, since the walk could no longer vouch for what dicom-rs
//! reads next.

use crate::volume::io::LoadError;
use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry};
use dicom_core::{Tag, VR};
use dicom_dictionary_std::StandardDataDictionary;
use std::fmt;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

/// Deepest sequence nesting walked. dicom-object builds nested sequences
/// by recursion, so a deeper file would also exhaust its stack; real files
/// nest a few levels.
pub(super) const MAX_NESTING: usize = 64;

/// The length of an element, item or sequence delimited by a marker.
const UNDEFINED: u32 = 0xFFFF_FFFF;

const ITEM: Tag = Tag(0xFFFE, 0xE000);
const ITEM_END: Tag = Tag(0xFFFE, 0xE00D);
const SEQUENCE_END: Tag = Tag(0xFFFE, 0xE0DD);
const PIXEL_DATA: Tag = Tag(0x7FE0, 0x0010);

/// How a data set is encoded after its file meta group.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Encoding {
    /// Implicit VR Little Endian: the VRs come from the data dictionary.
    Implicit,
    /// Explicit VR Little Endian (and the encapsulated syntaxes).
    Explicit,
    /// Deflated Explicit VR Little Endian: raw deflate after the meta group.
    Deflated,
}

/// Where a file's elements begin, as dicom-object reads them.
#[derive(Clone, Copy, Debug)]
pub(super) enum Start {
    /// A file meta group at byte `at` (just past `DICM`). `group_length`
    /// is the meta group's length where ocray supplies it (the file lacks
    /// (0002,0000)); `None` reads it from the file's (0002,0000).
    Meta { at: u64, group_length: Option<u32> },
    /// A bare data set from byte 0.
    Bare,
}

/// Checks every element length of `path` (see the module documentation);
/// `Ok` where the lengths fit, or where the file cannot be walked (dicom-rs
/// then reports what is wrong with it).
pub(super) fn check_lengths(path: &Path, start: Start, encoding: Encoding) -> Result<(), LoadError> {
    let refused = |m: String| LoadError::new(path, format!("truncated or corrupt DICOM file: {m}"));
    let Ok(f) = crate::input::open_regular(path) else { return Ok(()) };
    let Ok(size) = f.metadata().map(|m| m.len()) else { return Ok(()) };
    let mut r = BufReader::new(f);
    let (at, group_length) = match start {
        Start::Meta { at, group_length } => (at, group_length),
        Start::Bare => (0, None),
    };
    if r.seek(SeekFrom::Start(at)).is_err() {
        return Ok(());
    }
    let mut file = Walk { r, pos: at, end: size, explicit: true };
    if let Start::Meta { .. } = start {
        match file.meta(group_length) {
            Ok(()) => {}
            Err(Stop::End) => return Ok(()),
            Err(Stop::Refused(m)) => return Err(refused(m)),
        }
    }
    let result = match encoding {
        Encoding::Implicit | Encoding::Explicit => {
            file.explicit = encoding == Encoding::Explicit;
            let bound = Bound { end: size, within: Within::File };
            file.elements(bound, 0, Level::DataSet)
        }
        Encoding::Deflated => {
            // Positions count inflated bytes from the data set's start.
            let r = Inflated(flate2::read::DeflateDecoder::new(file.r));
            let mut inflated = Walk { r, pos: 0, end: u64::MAX, explicit: true };
            let bound = Bound { end: u64::MAX, within: Within::Inflated };
            inflated.elements(bound, 0, Level::DataSet)
        }
    };
    match result {
        Ok(()) | Err(Stop::End) => Ok(()),
        Err(Stop::Refused(m)) => Err(refused(m)),
    }
}

/// Why the walk stopped before the end.
enum Stop {
    /// A length does not fit: the message.
    Refused(String),
    /// The end of the data, or a structure dicom-rs refuses by itself
    /// before it reads another value.
    End,
}

/// A byte source the walk reads headers from and skips values in.
trait Input: Read {
    /// Skips `n` bytes; how many were skipped (fewer only at the end of a
    /// stream, or where the source fails).
    fn skip(&mut self, n: u64) -> u64;
}

impl<R: Read + Seek> Input for BufReader<R> {
    /// The file's length was checked first: a seek, within the file.
    fn skip(&mut self, n: u64) -> u64 {
        match i64::try_from(n).map(|n| self.seek_relative(n)) {
            Ok(Ok(())) => n,
            _ => 0,
        }
    }
}

/// An inflated data set: skipping reads (into a fixed buffer), and a
/// short skip is how the walk learns that a length is too long.
struct Inflated<R>(flate2::read::DeflateDecoder<R>);

impl<R: Read> Read for Inflated<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.read(buf)
    }
}

impl<R: Read> Input for Inflated<R> {
    fn skip(&mut self, n: u64) -> u64 {
        let mut buf = [0u8; 8192];
        let mut done = 0u64;
        while done < n {
            let want = (n - done).min(buf.len() as u64) as usize;
            match self.0.read(&mut buf[..want]) {
                Ok(0) | Err(_) => break,
                Ok(k) => done += k as u64,
            }
        }
        done
    }
}

/// What encloses the bytes being walked, for the errors.
#[derive(Clone, Copy)]
enum Within {
    File,
    Inflated,
    /// A defined-length sequence, by its tag.
    Sequence(Tag),
    /// A defined-length item of the sequence of this tag.
    Item(Tag),
}

impl fmt::Display for Within {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            Within::File => write!(f, "the file"),
            Within::Inflated => write!(f, "the inflated data set"),
            Within::Sequence(t) => write!(f, "sequence {t}"),
            Within::Item(t) => write!(f, "its item of sequence {t}"),
        }
    }
}

/// The byte at which the enclosing item, sequence or file ends.
#[derive(Clone, Copy)]
struct Bound {
    end: u64,
    within: Within,
}

/// Which elements [`Walk::elements`] walks.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Level {
    /// The data set, to its end.
    DataSet,
    /// An item up to its delimiter (its bound is the sequence's or above).
    UndefinedItem,
    /// An item up to the end of its defined length (its bound).
    DefinedItem,
}

/// One element (or item) header.
#[derive(Clone, Copy)]
struct Header {
    tag: Tag,
    /// Where the header begins.
    at: u64,
    /// The VR dicom-rs reads the value as: the file's (explicit VR, UN
    /// where unknown or an item tag) or the dictionary's (implicit VR).
    vr: VR,
    len: u32,
}

/// The walk's state: the source, the position in it, where it ends
/// (`u64::MAX` for a stream) and the VR form.
struct Walk<R> {
    r: R,
    pos: u64,
    end: u64,
    explicit: bool,
}

/// Explicit VRs whose length field is 2 bytes (PS3.5 7.1.2); every other
/// VR, and any VR dicom-rs does not know (read as UN), has 2 reserved
/// bytes and a 4-byte length.
pub(super) fn short_length(vr: VR) -> bool {
    use VR::*;
    matches!(vr, AE | AS | AT | CS | DA | DS | DT | FL | FD | IS | LO | LT | PN | SH | SL | SS | ST | TM | UI | UL | US)
}

/// The VR implicit VR reads `tag` as: dicom-rs' rule (the standard
/// dictionary, UN where it has no entry; pixel and overlay data are OW).
fn implicit_vr(tag: Tag) -> VR {
    if tag == PIXEL_DATA || (tag.0 >> 8 == 0x60 && tag.1 == 0x3000) {
        return VR::OW;
    }
    StandardDataDictionary.by_tag(tag).map(|e| e.vr().relaxed()).unwrap_or(VR::UN)
}

/// The size of one value of a binary VR. dicom-parser reads `len / size`
/// whole values of these but counts `len` bytes read, so a length that is
/// not a multiple leaves it reading its next header from the wrong byte,
/// past any check made here.
fn value_size(vr: VR) -> u32 {
    use VR::*;
    match vr {
        US | OW | SS => 2,
        AT | FL | OF | SL | OL | UL => 4,
        FD | OD | SV | OV | UV => 8,
        _ => 1,
    }
}

impl<R: Input> Walk<R> {
    /// Fills `buf`; `Stop::End` where the data ends first (dicom-rs reports
    /// a cut header, or ends the data set there).
    fn read(&mut self, buf: &mut [u8]) -> Result<(), Stop> {
        self.r.read_exact(buf).map_err(|_| Stop::End)?;
        self.pos += buf.len() as u64;
        Ok(())
    }

    /// An element header in the walk's VR form; item tags (group FFFE)
    /// have no VR in either form.
    fn header(&mut self) -> Result<Header, Stop> {
        let at = self.pos;
        let mut b = [0u8; 8];
        self.read(&mut b)?;
        let tag = Tag(u16::from_le_bytes([b[0], b[1]]), u16::from_le_bytes([b[2], b[3]]));
        let long = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
        if !self.explicit {
            return Ok(Header { tag, at, vr: implicit_vr(tag), len: long });
        }
        if tag.0 == 0xFFFE {
            return Ok(Header { tag, at, vr: VR::UN, len: long });
        }
        let vr = VR::from_binary([b[4], b[5]]).unwrap_or(VR::UN);
        let len = if short_length(vr) {
            u16::from_le_bytes([b[6], b[7]]) as u32
        } else {
            let mut l = [0u8; 4];
            self.read(&mut l)?;
            u32::from_le_bytes(l)
        };
        Ok(Header { tag, at, vr, len })
    }

    /// An item header (tag and length, no VR), inside a sequence or
    /// encapsulated pixel data.
    fn item_header(&mut self) -> Result<Header, Stop> {
        let at = self.pos;
        let mut b = [0u8; 8];
        self.read(&mut b)?;
        let tag = Tag(u16::from_le_bytes([b[0], b[1]]), u16::from_le_bytes([b[2], b[3]]));
        Ok(Header { tag, at, vr: VR::UN, len: u32::from_le_bytes([b[4], b[5], b[6], b[7]]) })
    }

    /// The bytes left before `bound` (and the end of the source).
    fn left(&self, bound: Bound) -> u64 {
        bound.end.min(self.end).saturating_sub(self.pos)
    }

    /// Refuses a header that itself runs past the end of its enclosing
    /// item or sequence (dicom-rs fails there too, after reading the value).
    fn inside(&self, h: &Header, what: &str, bound: Bound) -> Result<(), Stop> {
        if self.pos <= bound.end {
            return Ok(());
        }
        Err(Stop::Refused(format!(
            "{what} {} at byte {} runs past the end of {} at byte {}",
            h.tag, h.at, bound.within, bound.end
        )))
    }

    /// Refuses a defined length longer than what is left in `bound`.
    fn fits(&self, h: &Header, what: &str, bound: Bound) -> Result<(), Stop> {
        let left = self.left(bound);
        if h.len as u64 <= left {
            return Ok(());
        }
        Err(Stop::Refused(format!(
            "{what} {} at byte {} claims {} bytes, only {left} left in {}",
            h.tag, h.at, h.len, bound.within
        )))
    }

    /// Refuses a length that is not a whole number of `size`-byte `units`
    /// (see [`value_size`]).
    fn whole(&self, h: &Header, what: &str, size: u32, units: fmt::Arguments) -> Result<(), Stop> {
        if h.len.is_multiple_of(size) {
            return Ok(());
        }
        Err(Stop::Refused(format!(
            "{what} {} at byte {} has length {}, not a whole number of {size}-byte {units}",
            h.tag, h.at, h.len
        )))
    }

    /// Skips a defined-length value that fits `bound`.
    fn value(&mut self, h: &Header, what: &str, bound: Bound) -> Result<(), Stop> {
        self.fits(h, what, bound)?;
        let skipped = self.r.skip(h.len as u64);
        self.pos += skipped;
        if skipped < h.len as u64 {
            // A stream (an inflated data set) is measured by reading it.
            return Err(Stop::Refused(format!(
                "{what} {} at byte {} claims {} bytes, only {skipped} left in {}",
                h.tag, h.at, h.len, bound.within
            )));
        }
        Ok(())
    }

    /// The file meta group, as dicom-object reads it: (0002,0000) (unless
    /// ocray supplies `group_length`), then elements until their lengths
    /// add up to the group length, whatever their group.
    fn meta(&mut self, group_length: Option<u32>) -> Result<(), Stop> {
        let bound = Bound { end: self.end, within: Within::File };
        let group_length = match group_length {
            Some(len) => len,
            None => {
                let h = self.header()?;
                if h.tag != Tag(0x0002, 0x0000) || h.len != 4 {
                    return Err(Stop::End);
                }
                let mut v = [0u8; 4];
                self.read(&mut v)?;
                u32::from_le_bytes(v)
            }
        };
        let mut total = 0u32;
        while total < group_length {
            let h = self.header()?;
            if h.len == UNDEFINED {
                return Err(Stop::End);
            }
            self.value(&h, "file meta element", bound)?;
            total = total.saturating_add((self.pos - h.at) as u32);
        }
        Ok(())
    }

    /// The elements of the data set or of an item, up to the item's
    /// delimiter or, for a defined-length item, the end of `bound` (dicom-rs
    /// ends an item at the first of the two).
    fn elements(&mut self, bound: Bound, depth: usize, level: Level) -> Result<(), Stop> {
        loop {
            if level == Level::DefinedItem && self.pos == bound.end {
                return Ok(());
            }
            let h = self.header()?;
            self.inside(&h, "element", bound)?;
            if h.vr == VR::SQ {
                self.sequence(&h, bound, depth + 1)?;
            } else if h.tag == ITEM_END {
                // Closes an item; outside any, dicom-rs skips it.
                if level != Level::DataSet {
                    return Ok(());
                }
            } else if h.tag == PIXEL_DATA && h.len == UNDEFINED {
                self.fragments(&h, bound, depth + 1)?;
            } else if h.len == UNDEFINED {
                // dicom-rs reads any other undefined length as a sequence.
                self.sequence(&h, bound, depth + 1)?;
            } else {
                self.whole(&h, "element", value_size(h.vr), format_args!("{} values", h.vr))?;
                self.value(&h, "element", bound)?;
            }
        }
    }

    /// The items of a sequence, up to its delimiter or defined length.
    fn sequence(&mut self, sq: &Header, parent: Bound, depth: usize) -> Result<(), Stop> {
        if depth > MAX_NESTING {
            return Err(Stop::Refused(format!(
                "sequence {} at byte {} is nested deeper than {MAX_NESTING} levels",
                sq.tag, sq.at
            )));
        }
        let defined = sq.len != UNDEFINED;
        let bound = if defined {
            self.fits(sq, "sequence", parent)?;
            Bound { end: self.pos + sq.len as u64, within: Within::Sequence(sq.tag) }
        } else {
            parent
        };
        loop {
            if defined && self.pos == bound.end {
                return Ok(());
            }
            let h = self.item_header()?;
            self.inside(&h, "item", bound)?;
            match h.tag {
                ITEM if h.len == UNDEFINED => self.elements(bound, depth, Level::UndefinedItem)?,
                ITEM => {
                    self.fits(&h, "item", bound)?;
                    let item = Bound { end: self.pos + h.len as u64, within: Within::Item(sq.tag) };
                    self.elements(item, depth, Level::DefinedItem)?;
                }
                SEQUENCE_END => return Ok(()),
                // Not an item: dicom-rs stops with an error.
                _ => return Err(Stop::End),
            }
        }
    }

    /// Encapsulated pixel data: the basic offset table and the fragments,
    /// each a defined-length item, up to the sequence delimiter. dicom-rs
    /// reads the table as 4-byte offsets (`len / 4` of them, as with the
    /// binary VRs).
    fn fragments(&mut self, pixels: &Header, bound: Bound, depth: usize) -> Result<(), Stop> {
        if depth > MAX_NESTING {
            return Err(Stop::Refused(format!(
                "pixel data {} at byte {} is nested deeper than {MAX_NESTING} levels",
                pixels.tag, pixels.at
            )));
        }
        let mut first = true;
        loop {
            let h = self.item_header()?;
            self.inside(&h, "pixel data fragment", bound)?;
            match h.tag {
                // An undefined fragment length: dicom-rs refuses it.
                ITEM if h.len == UNDEFINED => return Err(Stop::End),
                ITEM if first => {
                    self.whole(&h, "basic offset table", 4, format_args!("offsets"))?;
                    self.value(&h, "basic offset table", bound)?;
                }
                ITEM => self.value(&h, "pixel data fragment", bound)?,
                SEQUENCE_END => return Ok(()),
                _ => return Err(Stop::End),
            }
            first = false;
        }
    }
}
