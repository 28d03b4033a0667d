//! A streaming check of a data set's element lengths against the file's
//! size, made before dicom-rs allocates whatever a corrupt header claims.

use crate::volume::io::LoadError;
use std::io::Read;
use std::path::Path;

/// Checks every element length of a data set against the bytes left in
/// the file, up to the pixel data (its length included), streaming:
/// dicom-rs allocates (and zeroes) whatever length a corrupt header
/// claims before it finds the file too short.
struct LengthScan<R> {
    r: R,
    pos: u64,
    size: u64,
}

/// Deepest sequence nesting scanned (bounds the recursion on corrupt input).
const MAX_NESTING: usize = 64;
const UNDEFINED: u32 = 0xFFFF_FFFF;

impl<R: Read + std::io::Seek> LengthScan<R> {
    /// An element header: tag, VR (explicit syntax) and length; `None` at
    /// the end of the file or where it cannot be read (dicom-rs reports it).
    fn header(&mut self, explicit: bool) -> Option<(u16, u16, Option<[u8; 2]>, u32)> {
        let mut b = [0u8; 8];
        self.r.read_exact(&mut b).ok()?;
        self.pos += 8;
        let (group, elem) = (u16::from_le_bytes([b[0], b[1]]), u16::from_le_bytes([b[2], b[3]]));
        if group == 0xFFFE || !explicit {
            return Some((group, elem, None, u32::from_le_bytes([b[4], b[5], b[6], b[7]])));
        }
        let vr = [b[4], b[5]];
        if matches!(
            &vr,
            b"OB" | b"OW" | b"OF" | b"SQ" | b"UT" | b"UN" | b"UC" | b"UR" | b"OD" | b"OL" | b"OV" | b"SV" | b"UV"
        ) {
            let mut l = [0u8; 4];
            self.r.read_exact(&mut l).ok()?;
            self.pos += 4;
            Some((group, elem, Some(vr), u32::from_le_bytes(l)))
        } else {
            Some((group, elem, Some(vr), u16::from_le_bytes([b[6], b[7]]) as u32))
        }
    }

    /// Skips a defined length; `Err` naming the element when the file is
    /// shorter.
    fn skip(&mut self, group: u16, elem: u16, len: u32) -> Result<bool, String> {
        let left = self.size.saturating_sub(self.pos);
        if len as u64 > left {
            return Err(format!(
                "truncated or corrupt DICOM file: element ({group:04X},{elem:04X}) at byte {} claims {len} bytes, only {left} left",
                self.pos
            ));
        }
        self.pos += len as u64;
        Ok(self.r.seek_relative(len as i64).is_ok())
    }

    /// Scans the elements of a data set (or of an undefined-length item,
    /// `nested` > 0, up to its delimiter).
    fn elements(&mut self, explicit: bool, nested: usize) -> Result<(), String> {
        while let Some((group, elem, vr, len)) = self.header(explicit) {
            match (group, elem) {
                (0xFFFE, 0xE00D) if nested > 0 => return Ok(()),
                _ if len == UNDEFINED => self.items(explicit && vr != Some(*b"UN"), nested + 1)?,
                (0x7FE0, 0x0010) if nested == 0 => return self.skip(group, elem, len).map(|_| ()),
                _ => {
                    if !self.skip(group, elem, len)? {
                        return Ok(());
                    }
                }
            }
        }
        Ok(())
    }

    /// Scans the items of an undefined-length sequence up to its delimiter.
    fn items(&mut self, explicit: bool, nested: usize) -> Result<(), String> {
        if nested > MAX_NESTING {
            return Err(format!("corrupt DICOM file: sequences nested deeper than {MAX_NESTING} levels"));
        }
        while let Some((group, elem, _, len)) = self.header(explicit) {
            match (group, elem, len) {
                (0xFFFE, 0xE0DD, _) => return Ok(()),
                (0xFFFE, 0xE000, UNDEFINED) => self.elements(explicit, nested)?,
                (0xFFFE, 0xE000, _) => {
                    if !self.skip(group, elem, len)? {
                        return Ok(());
                    }
                }
                // Not an item: dicom-rs reports the corruption.
                _ => return Ok(()),
            }
        }
        Ok(())
    }
}

/// [`LengthScan`] over `path`'s data set from byte `at`.
pub(super) fn check_lengths(path: &Path, at: u64, explicit: bool) -> Result<(), LoadError> {
    use std::io::Seek;
    let Ok(f) = std::fs::File::open(path) else { return Ok(()) };
    let size = f.metadata().map(|m| m.len()).unwrap_or(u64::MAX);
    let mut r = std::io::BufReader::new(f);
    if r.seek(std::io::SeekFrom::Start(at)).is_err() {
        return Ok(());
    }
    LengthScan { r, pos: at, size }.elements(explicit, 0).map_err(|m| LoadError::new(path, m))
}
