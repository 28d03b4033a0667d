//! The files a command writes, all or none: every output path is checked
//! before anything is rendered (a known extension, an existing folder, not
//! a folder, FIFO, device or link, not any file the command reads nor
//! another output), each is written to a temporary file beside its final
//! name, and all are renamed into place only once every one is complete.
//! A failure, a full disk or SIGINT / SIGTERM (exit 130 / 143) leaves
//! every earlier file as it was and no temporary file behind.

use super::inputs::Inputs;
use super::{CliError, CliResult};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Mutex;

/// Temporary files in flight, removed by the signal handler. Held by
/// [`Outputs::commit`] for all its renames, so that a signal waits for the
/// whole commit instead of stopping it half way.
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// True from the end of a commit until the next [`Outputs::check`]: every
/// output checked so far is in place, so the run has succeeded.
static COMMITTED: AtomicBool = AtomicBool::new(false);

/// A signal that arrived while [`COMMITTED`] (0: none), acted on by the
/// next [`Outputs::check`] (a batch's next job) instead of exiting with
/// outputs in place.
static DEFERRED: AtomicI32 = AtomicI32::new(0);

/// Installs the SIGINT / SIGTERM handler (once): before a commit, remove the
/// temporary files and exit 128 + the signal (exit 130 / 143 means nothing
/// was written); during a commit, wait for it; after it, let the run end
/// (it has succeeded) and stop before the next outputs instead.
fn install_signal_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
            return;
        };
        std::thread::spawn(move || {
            for sig in signals.forever() {
                let files = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
                if COMMITTED.load(Ordering::SeqCst) {
                    DEFERRED.store(sig, Ordering::SeqCst);
                    continue;
                }
                for f in files.iter() {
                    let _ = std::fs::remove_file(f);
                }
                std::process::exit(128 + sig);
            }
        });
    });
}

/// What an output holds, for its extension check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `.png` or `.npy`.
    Image,
    /// `.json` (profile, trace).
    Json,
}

/// The checked outputs of one command.
pub struct Outputs {
    finals: Vec<PathBuf>,
    staged: Vec<(PathBuf, PathBuf)>,
}

impl Outputs {
    /// Checks `outputs` against each other and against `inputs` (every
    /// file the command reads, looked up once: a batch checks each job's
    /// outputs against the same inputs, not a stat per input and job).
    pub fn check(outputs: &[(PathBuf, Kind)], inputs: &Inputs) -> CliResult<Outputs> {
        let mut seen: Vec<(PathBuf, Option<(u64, u64)>)> = vec![];
        for (path, kind) in outputs {
            let bad = |why: &str| CliError::input(format!("{}: {why}", path.display()));
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
            match kind {
                Kind::Image if ext != "png" && ext != "npy" => {
                    return Err(bad("unknown image format: use .png or .npy"))
                }
                Kind::Json if ext != "json" => return Err(bad("needs a .json name")),
                _ => {}
            }
            let name = path.file_name().ok_or_else(|| bad("not a file name"))?;
            let parent = match path.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            };
            if !parent.is_dir() {
                return Err(bad("its folder does not exist"));
            }
            // Before the refusal of links below: a link to an input is
            // reported as the input it would overwrite.
            if let Some(input) = std::fs::metadata(path).ok().and_then(|m| inputs.named((m.dev(), m.ino()))) {
                let link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
                let what = if link { "is a symbolic link to" } else { "is" };
                return Err(bad(&format!("{what} one of the inputs ({input}): ocray never overwrites an input")));
            }
            let id = match std::fs::symlink_metadata(path) {
                Ok(m) => {
                    let t = m.file_type();
                    if t.is_dir() {
                        return Err(bad("is a folder"));
                    }
                    if t.is_symlink() {
                        return Err(bad("is a symbolic link: ocray does not write through links"));
                    }
                    if t.is_fifo() || t.is_char_device() || t.is_block_device() || t.is_socket() {
                        return Err(bad("is not a regular file"));
                    }
                    Some((m.dev(), m.ino()))
                }
                Err(_) => None,
            };
            // The same file twice: by inode where it exists, else by name
            // in the (canonical) folder.
            let canon = parent.canonicalize().unwrap_or(parent.clone()).join(name);
            if seen.iter().any(|(c, i)| *c == canon || (id.is_some() && *i == id)) {
                return Err(bad("is named twice as an output"));
            }
            seen.push((canon, id));
        }
        install_signal_handler();
        // New outputs: an interruption from here on stops the run; one that
        // came after the last commit stops it now, before anything is made.
        {
            let _guard = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
            let sig = DEFERRED.swap(0, Ordering::SeqCst);
            if sig != 0 {
                std::process::exit(128 + sig);
            }
            COMMITTED.store(false, Ordering::SeqCst);
        }
        Ok(Outputs { finals: outputs.iter().map(|(p, _)| p.clone()).collect(), staged: vec![] })
    }

    /// Writes output `index` through `write` into a temporary file beside
    /// it (same extension); it goes into place at [`Outputs::commit`].
    pub fn stage<E: std::fmt::Display>(
        &mut self,
        index: usize,
        write: impl FnOnce(&Path) -> Result<(), E>,
    ) -> CliResult<()> {
        let path = self.finals[index].clone();
        let ext = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default();
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = path.with_file_name(format!(".{stem}.ocray-{}-{index}.{ext}", std::process::id()));
        if let Ok(mut f) = IN_FLIGHT.lock() {
            f.push(tmp.clone());
        }
        self.staged.push((tmp.clone(), path.clone()));
        // Errors name the final file, not the temporary one.
        let tmp_prefix = format!("{}: ", tmp.display());
        let fail = |e: String| {
            let e = e.replace(&tmp_prefix, "").replace(&tmp.display().to_string(), &path.display().to_string());
            CliError::input(format!("{}: {e}", path.display()))
        };
        write(&tmp).map_err(|e| fail(e.to_string()))?;
        // On disk before the rename, so a crash never shows a short file.
        std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(|e| fail(e.to_string()))?;
        Ok(())
    }

    /// Renames every staged file into place, SIGINT and SIGTERM held off
    /// until all are (the handler waits for the list's lock held here).
    pub fn commit(mut self) -> CliResult<()> {
        let staged = std::mem::take(&mut self.staged);
        let mut in_flight = IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
        for (i, (tmp, dst)) in staged.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, dst) {
                // Put nothing more in place; remove what is left.
                for (t, _) in &staged[i..] {
                    let _ = std::fs::remove_file(t);
                }
                forget_in(&mut in_flight, &staged);
                return Err(CliError::input(format!("{}: {e}", dst.display())));
            }
        }
        forget_in(&mut in_flight, &staged);
        COMMITTED.store(true, Ordering::SeqCst);
        Ok(())
    }
}

/// Drops `staged` temporaries from the signal handler's list.
fn forget(staged: &[(PathBuf, PathBuf)]) {
    forget_in(&mut IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner()), staged);
}

/// [`forget`] with the list's lock held.
fn forget_in(in_flight: &mut Vec<PathBuf>, staged: &[(PathBuf, PathBuf)]) {
    in_flight.retain(|p| !staged.iter().any(|(t, _)| t == p));
}

impl Drop for Outputs {
    /// A command that failed before [`Outputs::commit`] leaves no
    /// temporary file (and no new final file).
    fn drop(&mut self) {
        for (tmp, _) in &self.staged {
            let _ = std::fs::remove_file(tmp);
        }
        forget(&self.staged);
    }
}
