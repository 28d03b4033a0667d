//! Opening input files safely: only regular files (a FIFO or a device such
//! as `/dev/zero` would block or never end), and small files read with a
//! size cap.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Largest text input (TF, conformance suite) read whole.
pub const MAX_TEXT: u64 = 64 << 20;

/// The reason `path` is not a regular file, if it is not one (following
/// links, so a link to `/dev/zero` is refused too).
pub fn not_regular(path: &Path) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    let t = std::fs::metadata(path).ok()?.file_type();
    if t.is_file() {
        None
    } else if t.is_dir() {
        Some("is a folder, not a file")
    } else if t.is_fifo() {
        Some("is a FIFO, not a regular file")
    } else if t.is_char_device() || t.is_block_device() {
        Some("is a device, not a regular file")
    } else {
        Some("is not a regular file")
    }
}

/// Opens `path` for reading when it is a regular file.
pub fn open_regular(path: &Path) -> io::Result<File> {
    if let Some(why) = not_regular(path) {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, why));
    }
    File::open(path)
}

/// Reads a regular file of at most `max` bytes.
pub fn read_capped(path: &Path, max: u64) -> io::Result<Vec<u8>> {
    let f = open_regular(path)?;
    let too_large = || io::Error::new(io::ErrorKind::InvalidData, format!("larger than {} MiB", max >> 20));
    // A regular file's length is known: refuse it unread, and reserve it
    // fallibly (the file, not this process, chose the size).
    let len = f.metadata()?.len();
    if len > max {
        return Err(too_large());
    }
    let mut out = Vec::new();
    out.try_reserve_exact(usize::try_from(len).unwrap_or(usize::MAX)).map_err(|_| {
        io::Error::new(io::ErrorKind::OutOfMemory, format!("not enough memory for the file: {} MiB", len >> 20))
    })?;
    f.take(max.saturating_add(1)).read_to_end(&mut out)?;
    if out.len() as u64 > max {
        return Err(too_large());
    }
    Ok(out)
}

/// [`read_capped`] as UTF-8 text.
pub fn read_text(path: &Path, max: u64) -> io::Result<String> {
    String::from_utf8(read_capped(path, max)?).map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Bytes of memory this process may still use: `MemAvailable` from
/// `/proc/meminfo`, or the cgroup's `memory.max` less its current use, or
/// the address-space limit (`ulimit -v`, `prlimit --as`) less the address
/// space in use, whichever is lowest; `OCRAY_MEMORY_MIB` caps it (for tests
/// and shared machines). `None` where none of these is known.
pub fn memory_available() -> Option<u64> {
    let mut best: Option<u64> = None;
    let mut take = |v: u64| best = Some(best.map_or(v, |b| b.min(v)));
    if let Ok(text) = std::fs::read_to_string("/proc/meminfo") {
        if let Some(kb) = text
            .lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
        {
            take(kb * 1024);
        }
    }
    let read = |p: &str| std::fs::read_to_string(p).ok().and_then(|t| t.trim().parse::<u64>().ok());
    if let (Some(max), Some(cur)) = (read("/sys/fs/cgroup/memory.max"), read("/sys/fs/cgroup/memory.current")) {
        take(max.saturating_sub(cur));
    }
    if let Some(left) = address_space_left() {
        take(left);
    }
    if let Some(mib) = std::env::var("OCRAY_MEMORY_MIB").ok().and_then(|v| v.trim().parse::<u64>().ok()) {
        take(mib.saturating_mul(1 << 20));
    }
    best
}

/// `bytes` for a message: GiB with one decimal from 1 GiB, whole MiB below.
fn size(bytes: u64) -> String {
    if bytes >= 1 << 30 {
        format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
    } else {
        format!("{} MiB", bytes.div_ceil(1 << 20))
    }
}

/// The address space this process may still map under its soft
/// `RLIMIT_AS` (from `/proc/self/limits`), less what it maps now (`VmSize`
/// of `/proc/self/status`); `None` without a limit. An allocation past it
/// fails however much memory the machine has.
fn address_space_left() -> Option<u64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let soft = limits.lines().find(|l| l.starts_with("Max address space"))?.split_whitespace().nth(3)?;
    let limit = soft.parse::<u64>().ok()?; // "unlimited" does not parse: no limit
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib = status.lines().find(|l| l.starts_with("VmSize:"))?.split_whitespace().nth(1)?.parse::<u64>().ok()?;
    Some(limit.saturating_sub(kib.saturating_mul(1024)))
}

/// Claims below this many bytes are not checked by [`check_memory`].
const CHECK_FROM_BYTES: u64 = 16 << 20;

/// An error message when `bytes` more would exceed [`memory_available`]
/// (claims of 16 MiB and more).
pub fn check_memory(bytes: u64, what: &str) -> Result<(), String> {
    // Small claims pass unread: the look-up reads /proc and the cgroup's
    // files (tens of µs), and every render checks its image, so a frame of
    // many small regions (a cluster's tiles) paid it for each.
    if bytes < CHECK_FROM_BYTES {
        return Ok(());
    }
    match memory_available() {
        Some(avail) if bytes > avail => {
            Err(format!("{what} needs {} of memory, {} available", size(bytes), size(avail)))
        }
        _ => Ok(()),
    }
}
