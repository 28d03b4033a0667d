//! The files a command reads, so that no output lands on one: a volume
//! and every file its header points to (data files, the `.img` of a NIfTI
//! pair, a series' DICOM files), a TF file, a batch manifest. Known by
//! `(device, inode)`, so that a hard link or a symbolic link to one counts
//! as the file itself.

use std::collections::{HashMap, HashSet};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// The files a command reads (missing ones left out: nothing can be
/// overwritten there, and the load names them).
#[derive(Default)]
pub struct Inputs {
    /// Each file's name for messages, by `(device, inode)`.
    files: HashMap<(u64, u64), String>,
    /// Paths already looked up: a batch names one volume in many jobs,
    /// and reads its headers once.
    seen: HashSet<PathBuf>,
}

impl Inputs {
    /// Adds a file read as it is (a TF, a manifest).
    pub fn file(&mut self, path: &Path) {
        if self.seen.insert(path.to_path_buf()) {
            self.add(path, path.display().to_string());
        }
    }

    /// Adds a volume (a file or a DICOM folder) and every file its load
    /// reads ([`ocray::volume::sources`], from the headers alone). A header
    /// that cannot be read adds the path alone: its load fails with the
    /// same error before any output is written.
    pub fn volume(&mut self, path: &Path) {
        if !self.seen.insert(path.to_path_buf()) {
            return;
        }
        let sources = ocray::volume::sources(path).unwrap_or_default();
        let shown = path.display().to_string();
        self.add(path, shown.clone());
        for f in sources {
            // Each is a file of `path`'s (its data, a pair's other half, a
            // series' slice): the message names both.
            let name = if f == path { shown.clone() } else { format!("{}, read for {shown}", f.display()) };
            self.add(&f, name);
        }
    }

    /// Adds what a render or a comparison reads: its volume (none for the
    /// built-in scene) and its TF file (none for a preset).
    pub fn render(&mut self, volume: Option<&Path>, tf: Option<&Path>) {
        if let Some(v) = volume {
            self.volume(v);
        }
        if let Some(t) = tf {
            self.file(t);
        }
    }

    /// [`Inputs::render`] into a new set.
    pub fn of_render(volume: Option<&Path>, tf: Option<&Path>) -> Inputs {
        let mut inputs = Inputs::default();
        inputs.render(volume, tf);
        inputs
    }

    /// Records `path` under `name` (the first name given a file is kept).
    fn add(&mut self, path: &Path, name: String) {
        if let Ok(m) = std::fs::metadata(path) {
            self.files.entry((m.dev(), m.ino())).or_insert(name);
        }
    }

    /// The name of the input that is the file `(device, inode)`, if one is.
    pub fn named(&self, id: (u64, u64)) -> Option<&str> {
        self.files.get(&id).map(String::as_str)
    }
}
