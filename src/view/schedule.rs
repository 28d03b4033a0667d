//! Who renders next: one render at a time per backend, the waiting clients
//! (WebSocket sessions and HTTP requests alike) served round robin, each
//! with at most one pending state, which a newer state replaces. A client
//! whose previous frame is still being written to it is passed over until
//! it has been, so a slow reader holds one frame, never a queue, and the
//! others go on.

use super::frames::{ApiError, Quality, Rendered};
use super::request::Request;
use std::collections::BTreeMap;
use std::sync::{Condvar, Mutex, MutexGuard};
use tokio::sync::{mpsc, oneshot};

/// Most clients at once (WebSocket sessions and waiting HTTP requests).
pub const MAX_CLIENTS: usize = 64;

/// The frame time reduced frames aim at, seconds (about 30 frames a second).
const DRAG_TARGET: f64 = 0.030;

/// The steps of a reduced frame's scale.
const DRAG_STEP: f64 = 0.125;

/// Where an answer goes.
pub enum Reply {
    /// An HTTP request waiting for its one answer.
    Http(oneshot::Sender<Result<Rendered, ApiError>>),
    /// An HTTP request for a TF as SPEC JSON (`POST /api/tf`).
    Tf(oneshot::Sender<Result<String, ApiError>>),
    /// A WebSocket session: the answer to its state `id`.
    Ws(mpsc::UnboundedSender<Answer>, u64),
}

/// A WebSocket session's answer to one state.
pub struct Answer {
    /// The state's id.
    pub id: u64,
    /// Whether it was rendered as a reduced (dragging) frame.
    pub dragging: bool,
    /// The frame, or why not.
    pub result: Result<Rendered, ApiError>,
}

/// One state to render.
pub struct Job {
    /// The decoded request.
    pub request: Request,
    /// A reduced frame (the user is dragging).
    pub dragging: bool,
    /// Where the answer goes.
    pub reply: Reply,
}

/// The size and JPEG quality of one client's reduced frames, tuned from
/// the time its last ones took.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DragControl {
    /// Fraction of the still's width and height, 0.5–1.
    pub scale: f64,
}

impl Default for DragControl {
    fn default() -> DragControl {
        DragControl { scale: 0.75 }
    }
}

impl DragControl {
    /// The frame's quality for a state.
    pub fn quality(&self, dragging: bool) -> Quality {
        if dragging {
            // 60 at half size, 85 at full: a smaller frame is shown
            // enlarged, where JPEG's blocks show more.
            let q = 60.0 + 25.0 * (self.scale - 0.5) / 0.5;
            Quality::Drag { scale: self.scale, quality: q.round().clamp(1.0, 100.0) as u8 }
        } else {
            Quality::Still
        }
    }

    /// Moves the scale one step of [`DRAG_STEP`] toward the one whose
    /// frame would take [`DRAG_TARGET`], from a frame at `scale` that took
    /// `seconds` (time grows with the pixels, the square of the scale),
    /// when it took more than 30 % longer or shorter. Few sizes and few
    /// changes: a new size is a new set-up of the backend's tables (20 ms
    /// for the engine on two cores), which a scale moving every frame would
    /// pay every frame.
    pub fn tune(&mut self, scale: f64, seconds: f64) {
        if seconds <= 0.0 || (0.7..=1.3).contains(&(seconds / DRAG_TARGET)) {
            return;
        }
        let wanted = scale * (DRAG_TARGET / seconds).sqrt();
        let step = if wanted > self.scale { DRAG_STEP } else { -DRAG_STEP };
        if (wanted - self.scale).abs() >= DRAG_STEP / 2.0 {
            self.scale = ((self.scale + step) / DRAG_STEP).round() * DRAG_STEP;
        }
        self.scale = self.scale.clamp(0.5, 1.0);
    }
}

#[derive(Default)]
struct Client {
    pending: Option<Job>,
    busy: bool,
    drag: DragControl,
}

#[derive(Default)]
struct State {
    clients: BTreeMap<u64, Client>,
    next_id: u64,
    /// The client served last: the next is the first after it.
    cursor: u64,
    stopping: bool,
}

/// The queue between the connections and the render worker.
#[derive(Default)]
pub struct Scheduler {
    state: Mutex<State>,
    wake: Condvar,
}

impl Scheduler {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A poisoned lock means a panic elsewhere; the state itself is
        // still consistent (every change is a single assignment).
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A new client's id, or `None` when [`MAX_CLIENTS`] are connected.
    pub fn join(&self) -> Option<u64> {
        let mut s = self.lock();
        if s.clients.len() >= MAX_CLIENTS || s.stopping {
            return None;
        }
        s.next_id += 1;
        let id = s.next_id;
        s.clients.insert(id, Client::default());
        Some(id)
    }

    /// The client has gone: its pending state is dropped.
    pub fn leave(&self, client: u64) {
        self.lock().clients.remove(&client);
    }

    /// The client's latest state, replacing the one waiting (if any).
    pub fn submit(&self, client: u64, job: Job) {
        let mut s = self.lock();
        if let Some(c) = s.clients.get_mut(&client) {
            c.pending = Some(job);
            self.wake.notify_one();
        }
    }

    /// The client has been written its frame: it may be served again.
    pub fn written(&self, client: u64) {
        let mut s = self.lock();
        if let Some(c) = s.clients.get_mut(&client) {
            c.busy = false;
            if c.pending.is_some() {
                self.wake.notify_one();
            }
        }
    }

    /// Tunes the client's reduced frames from one that took `seconds`.
    pub fn tune(&self, client: u64, scale: f64, seconds: f64) {
        if let Some(c) = self.lock().clients.get_mut(&client) {
            c.drag.tune(scale, seconds);
        }
    }

    /// Waits for the next job, round robin over the clients with a state
    /// waiting and no frame being written; `None` once stopped.
    pub fn next(&self) -> Option<(u64, Job, DragControl)> {
        let mut s = self.lock();
        loop {
            if s.stopping {
                return None;
            }
            let ready = |(id, c): (&u64, &Client)| (c.pending.is_some() && !c.busy).then_some(*id);
            let after = s.clients.range(s.cursor + 1..).find_map(ready);
            let pick = after.or_else(|| s.clients.range(..=s.cursor).find_map(ready));
            if let Some(id) = pick {
                s.cursor = id;
                if let Some(c) = s.clients.get_mut(&id) {
                    if let Some(job) = c.pending.take() {
                        c.busy = true;
                        return Some((id, job, c.drag));
                    }
                }
            }
            s = self.wake.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// Stops the worker: [`Scheduler::next`] returns `None`.
    pub fn stop(&self) {
        self.lock().stopping = true;
        self.wake.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job() -> (Job, oneshot::Receiver<Result<Rendered, ApiError>>) {
        let (tx, rx) = oneshot::channel();
        (Job { request: Request::default(), dragging: false, reply: Reply::Http(tx) }, rx)
    }

    #[test]
    fn clients_are_served_round_robin_and_a_busy_one_waits() {
        let s = Scheduler::default();
        let a = s.join().unwrap();
        let b = s.join().unwrap();
        s.submit(a, job().0);
        s.submit(b, job().0);
        assert_eq!(s.next().unwrap().0, a);
        // a's frame is not written yet: its next state waits, b goes first.
        s.submit(a, job().0);
        assert_eq!(s.next().unwrap().0, b);
        s.written(a);
        s.written(b);
        s.submit(b, job().0);
        assert_eq!(s.next().unwrap().0, a);
        assert_eq!(s.next().unwrap().0, b);
    }

    #[test]
    fn a_newer_state_replaces_the_waiting_one() {
        let s = Scheduler::default();
        let a = s.join().unwrap();
        let (first, mut first_rx) = job();
        s.submit(a, first);
        let (second, _rx) = job();
        s.submit(a, second);
        let (_, j, _) = s.next().unwrap();
        drop(j);
        // The first job's reply was dropped unanswered: replaced.
        assert!(first_rx.try_recv().is_err());
        s.stop();
        assert!(s.next().is_none());
    }

    #[test]
    fn clients_are_capped() {
        let s = Scheduler::default();
        let ids: Vec<u64> = (0..MAX_CLIENTS).map(|_| s.join().unwrap()).collect();
        assert!(s.join().is_none());
        s.leave(ids[0]);
        assert!(s.join().is_some());
    }

    #[test]
    fn reduced_frames_move_toward_the_target_time() {
        let mut d = DragControl::default();
        d.tune(0.75, 0.120);
        assert!(d.scale < 0.75 && d.scale >= 0.5);
        let mut d = DragControl::default();
        d.tune(0.75, 0.005);
        assert!(d.scale > 0.75 && d.scale <= 1.0);
        assert!(matches!(d.quality(false), Quality::Still));
        // Near the target the size stays; it moves in steps of 1/8.
        let mut d = DragControl::default();
        d.tune(0.75, 0.033);
        assert_eq!(d.scale, 0.75);
        d.tune(0.75, 0.060);
        assert_eq!(d.scale, 0.625);
    }
}
