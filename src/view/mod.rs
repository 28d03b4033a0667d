//! `ocray view`: an HTTP and WebSocket server that renders the volumes it
//! was given for a browser (docs/viewer.md is the protocol). The server
//! keeps one backend for all its frames; the connections run on a small
//! async runtime, the renders on one worker thread fed round robin
//! ([`schedule`]).
//!
//! [`Viewer::start`] binds, starts and returns at once; the caller prints
//! [`Viewer::url`] (the library never prints) and calls [`Viewer::stop`],
//! or drops it, to end.

pub mod frames;
mod listen;
pub mod request;
pub mod schedule;
mod server;
mod ws;

use crate::render::{normalised_histogram, Backend, Normalise};
use frames::{Renderer, Served};
use schedule::Scheduler;
use serde_json::{json, Map, Value};
use std::net::{IpAddr, SocketAddr, TcpListener};
use std::sync::Arc;
use std::thread::JoinHandle;

/// The page, one file with its script and style.
pub const PAGE: &str = include_str!("page.html");

/// How to serve.
#[derive(Clone, Debug)]
pub struct ViewConfig {
    /// The address to bind (default loopback).
    pub host: IpAddr,
    /// The port (0: a free one).
    pub port: u16,
    /// The token every `/api` request must carry.
    pub token: String,
    /// The path the server is reached under, for the URL it reports (for
    /// a proxy such as jupyter-server-proxy: `/proxy/8890/`); default `/`.
    pub base_url: String,
    /// The page's starting view, as request keys.
    pub start: Map<String, Value>,
    /// The CPU backend's worker threads (`None`: every core).
    pub threads: Option<usize>,
    /// Origins (`scheme://host[:port]`) besides the server's own whose
    /// pages may open the WebSocket, and whose hosts pass the `Host` check:
    /// a proxy in front of the server (jupyter-server-proxy).
    pub allow_origins: Vec<String>,
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address cannot be bound (in use, not this machine's).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The system's reason.
        source: std::io::Error,
    },
    /// The starting view does not render.
    #[error("the starting view: {0}")]
    Start(String),
    /// The runtime or a thread could not be made.
    #[error("cannot start the server: {0}")]
    Runtime(std::io::Error),
}

/// A running server.
pub struct Viewer {
    url: String,
    addr: SocketAddr,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    runtime: Option<tokio::runtime::Runtime>,
    worker: Option<JoinHandle<()>>,
    scheduler: Arc<Scheduler>,
}

/// A random token: 128 bits from the system's generator, in hex.
pub fn random_token() -> Result<String, std::io::Error> {
    let mut b = [0u8; 16];
    getrandom::fill(&mut b).map_err(|e| std::io::Error::other(e.to_string()))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// Whether `ip` is a loopback address (the default, where the server also
/// refuses other sites' pages: `Host` and `Origin` checks).
pub fn is_loopback(ip: IpAddr) -> bool {
    match ip {
        IpAddr::V4(v) => v.is_loopback(),
        IpAddr::V6(v) => v.is_loopback() || v.to_ipv4_mapped().is_some_and(|m| m.is_loopback()),
    }
}

pub use crate::one_line;

impl Viewer {
    /// Binds `config`'s address, checks that the starting view renders
    /// on every volume's set-up, and serves `volumes` with `backend` until
    /// stopped.
    pub fn start(config: ViewConfig, volumes: Vec<Served>, backend: Box<dyn Backend>) -> Result<Viewer, ViewError> {
        let start = request::decode_map(&config.start).map_err(ViewError::Start)?;
        for v in &volumes {
            let params =
                start.render.params(v.default_n, crate::correction::Correction::Ctf).map_err(ViewError::Start)?;
            crate::render::camera_json(&v.volume, &params).map_err(|e| ViewError::Start(e.to_string()))?;
        }
        let addr = SocketAddr::new(config.host, config.port);
        let listener = TcpListener::bind(addr).map_err(|source| ViewError::Bind { addr, source })?;
        let addr = listener.local_addr().map_err(|source| ViewError::Bind { addr, source })?;
        listener.set_nonblocking(true).map_err(ViewError::Runtime)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("ocray-view")
            .enable_all()
            .build()
            .map_err(ViewError::Runtime)?;
        let volumes = Arc::new(volumes);
        let scheduler = Arc::new(Scheduler::default());
        let info = volumes_json(&volumes, &config.start);
        let mut renderer = Renderer::new(backend, Arc::clone(&volumes), config.threads);
        let sched = Arc::clone(&scheduler);
        let worker = std::thread::Builder::new()
            .name("ocray-view-render".into())
            .spawn(move || server::work(&mut renderer, &sched))
            .map_err(ViewError::Runtime)?;
        let (tx, rx) = tokio::sync::oneshot::channel();
        let app = server::App::new(
            config.token.clone(),
            is_loopback(config.host),
            config.allow_origins.clone(),
            Arc::clone(&scheduler),
            info,
            config.start,
        );
        let served = {
            let _guard = runtime.enter();
            tokio::net::TcpListener::from_std(listener).map_err(ViewError::Runtime)?
        };
        runtime.spawn(server::serve(served, app, rx));
        let host = match config.host {
            IpAddr::V6(v) => format!("[{v}]"),
            IpAddr::V4(v) => v.to_string(),
        };
        let mut base = config.base_url.clone();
        if !base.starts_with('/') {
            base.insert(0, '/');
        }
        if !base.ends_with('/') {
            base.push('/');
        }
        let url = format!("http://{host}:{}{base}?token={}", addr.port(), config.token);
        Ok(Viewer { url, addr, shutdown: Some(tx), runtime: Some(runtime), worker: Some(worker), scheduler })
    }

    /// The page's URL with its token.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The bound address (with the port chosen where 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops serving: open connections are closed, the worker ends.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        self.scheduler.stop();
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(std::time::Duration::from_secs(2));
        }
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.halt();
    }
}

/// `/api/volumes`' answer: each volume's facts and histogram, the
/// starting view, the TF presets and the limits.
fn volumes_json(volumes: &[Served], start: &Map<String, Value>) -> Value {
    let list: Vec<Value> = volumes
        .iter()
        .map(|s| {
            let v = &s.volume;
            let (lo, hi) = v.default_lo_hi();
            let hist = normalised_histogram(v, &Normalise { lo, hi }, None);
            let orientation = v.transform().map(|t| json!({"ras": t.rows()}));
            json!({
                "id": s.id,
                "name": s.name,
                "path": s.path,
                "dims": v.dims(),
                "type": v.dtype().name(),
                "spacing": v.spacing(),
                "value_range": v.value_range(),
                "lo": lo,
                "hi": hi,
                "histogram": hist.to_vec(),
                "orientation": orientation,
                "default_n": s.default_n,
                "default_tf": s.default_tf,
            })
        })
        .collect();
    let presets: Vec<Value> = crate::tf::catalogue()
        .into_iter()
        .map(|(name, description, units)| json!({"name": name, "description": description, "units": units.name()}))
        .collect();
    json!({
        "volumes": list,
        "start": start,
        "presets": presets,
        "limits": {
            "max_side": request::MAX_SIDE,
            "max_pixels": request::MAX_PIXELS,
            "max_n": request::MAX_N,
            "max_body": request::MAX_BODY,
        },
    })
}
