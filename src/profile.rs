//! Per-stage GPU timings: totals per stage, per-cell events, and writers for
//! the profile JSON and the Chrome trace-event format (opens in Perfetto).

use serde_json::json;
use std::path::Path;

/// One timed interval on the device.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Stage name (`upload`, `interpolate`, `composite`, `march`, `readback`).
    pub stage: String,
    /// Cell index, where the stage is per cell.
    pub cell: Option<usize>,
    /// Start, nanoseconds from the first timestamp of the frame.
    pub start_ns: f64,
    /// Duration in nanoseconds.
    pub duration_ns: f64,
}

/// The timings of one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Profile {
    /// Device name.
    pub device: String,
    /// Wall-clock seconds of the render call.
    pub wall_s: f64,
    /// Every event, in submission order.
    pub events: Vec<Event>,
}

/// Total of one stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageTotal {
    /// Stage name.
    pub stage: String,
    /// Number of events.
    pub count: usize,
    /// Sum of durations, seconds.
    pub total_s: f64,
}

impl Profile {
    /// Totals per stage, in the order stages first appear.
    pub fn totals(&self) -> Vec<StageTotal> {
        let mut out: Vec<StageTotal> = vec![];
        for e in &self.events {
            match out.iter_mut().find(|t| t.stage == e.stage) {
                Some(t) => {
                    t.count += 1;
                    t.total_s += e.duration_ns * 1e-9;
                }
                None => out.push(StageTotal { stage: e.stage.clone(), count: 1, total_s: e.duration_ns * 1e-9 }),
            }
        }
        out
    }

    /// The profile JSON (schema in the README).
    pub fn to_json(&self) -> serde_json::Value {
        json!({
            "device": self.device,
            "wall_s": self.wall_s,
            "gpu_s": self.totals().iter().map(|t| t.total_s).sum::<f64>(),
            "stages": self.totals().iter().map(|t| json!({"stage": t.stage, "count": t.count, "total_s": t.total_s})).collect::<Vec<_>>(),
            "events": self.events.iter().map(|e| json!({
                "stage": e.stage, "cell": e.cell, "start_ns": e.start_ns, "duration_ns": e.duration_ns
            })).collect::<Vec<_>>(),
        })
    }

    /// Chrome trace-event JSON: complete (`"ph": "X"`) events in microseconds.
    pub fn to_trace(&self) -> serde_json::Value {
        json!({"traceEvents": self.trace_events(1, 0.0), "displayTimeUnit": "ns", "otherData": {"device": self.device}})
    }

    /// Trace events of this frame on track `tid`, `offset_us` later.
    fn trace_events(&self, tid: usize, offset_us: f64) -> Vec<serde_json::Value> {
        self.events
            .iter()
            .map(|e| {
                let name = match e.cell {
                    Some(c) => format!("{} {c}", e.stage),
                    None => e.stage.clone(),
                };
                json!({
                    "name": name, "cat": e.stage, "ph": "X", "pid": 1, "tid": tid,
                    "ts": offset_us + e.start_ns / 1000.0, "dur": e.duration_ns / 1000.0,
                    "args": {"cell": e.cell}
                })
            })
            .collect()
    }

    /// Writes [`Profile::to_json`] to `path`.
    pub fn write_json(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_json().to_string())
    }

    /// Writes [`Profile::to_trace`] to `path`.
    pub fn write_trace(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_trace().to_string())
    }
}

/// The profiles of many frames (a batch's jobs, a turntable's frames):
/// `(index, seconds from the start of the run, profile)` each, as
/// `{"jobs": [{"index", "start_s", ...Profile::to_json}]}`.
pub fn jobs_json(frames: &[(usize, f64, &Profile)]) -> serde_json::Value {
    let jobs: Vec<_> = frames
        .iter()
        .map(|(i, t, p)| {
            let mut v = p.to_json();
            v["index"] = json!(i);
            v["start_s"] = json!(t);
            v
        })
        .collect();
    json!({ "jobs": jobs })
}

/// One Chrome trace of many frames: a track (thread) per job, named
/// `job N`, each frame's events placed at its start in the run.
pub fn jobs_trace(frames: &[(usize, f64, &Profile)]) -> serde_json::Value {
    let mut events = vec![];
    for (i, t, p) in frames {
        events.push(
            json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": i + 1, "args": {"name": format!("job {i}")}}),
        );
        events.extend(p.trace_events(i + 1, t * 1e6));
    }
    let device = frames.first().map(|f| f.2.device.clone()).unwrap_or_default();
    json!({"traceEvents": events, "displayTimeUnit": "ns", "otherData": {"device": device}})
}
