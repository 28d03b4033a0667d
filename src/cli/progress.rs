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

/// A spinner for one long step (loading, rendering) of a single render:
/// it appears only when the step lasts longer than a second, on a terminal,
/// without `--quiet`, showing the step and the time spent; dropped, it
/// clears its line.
pub struct Spinner {
    done: Option<std::sync::mpsc::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Spinner {
    /// Starts timing `what`.
    pub fn start(what: String, quiet: bool) -> Spinner {
        if quiet || !std::io::stderr().is_terminal() {
            return Spinner { done: None, thread: None };
        }
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let thread = std::thread::spawn(move || {
            let wait = std::time::Duration::from_secs(1);
            if rx.recv_timeout(wait) != Err(std::sync::mpsc::RecvTimeoutError::Timeout) {
                return;
            }
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
                bar.set_style(style);
            }
            bar.set_message(what);
            bar.enable_steady_tick(std::time::Duration::from_millis(120));
            // Until the step ends (a message or the sender dropped).
            let _ = rx.recv();
            bar.finish_and_clear();
        });
        Spinner { done: Some(tx), thread: Some(thread) }
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        if let Some(tx) = self.done.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
