//! The progress bar of `batch` and `turntable`: on stderr, hidden when
//! stderr is not a terminal or with `--quiet`, so logs and pipes stay clean.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Jobs done of a known total, the current job, and the time left.
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar over `total` items; hidden when `quiet` or stderr is no terminal.
    pub fn new(total: u64, quiet: bool) -> Progress {
        let target = if quiet || !std::io::stderr().is_terminal() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        };
        let bar = ProgressBar::with_draw_target(Some(total), target);
        if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} done, {eta} left  {wide_msg}") {
            bar.set_style(style);
        }
        Progress { bar }
    }

    /// Shows `what` as the item now running.
    pub fn start(&self, what: &str) {
        self.bar.set_message(what.to_string());
    }

    /// One more item done.
    pub fn finish_one(&self) {
        self.bar.inc(1);
    }

    /// Removes the bar (before the table is printed).
    pub fn done(&self) {
        self.bar.finish_and_clear();
    }
}
