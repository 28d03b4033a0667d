//! The HTTP side of the viewer: the routes, the token, the `Host` and
//! `Origin` checks, and the render worker's loop.

use super::frames::{ApiError, Quality, Renderer};
use super::request::{self, MAX_BODY};
use super::schedule::{Answer, Job, Reply, Scheduler};
use axum::body::Body;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{FromRequestParts, State};
use axum::http::{header, HeaderMap, HeaderValue, Request, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use serde_json::{json, Map, Value};
use std::sync::Arc;
use std::time::Instant;

/// What every handler shares.
#[derive(Clone)]
pub struct App {
    token: Arc<str>,
    loopback: bool,
    /// Extra origins (a proxy's), lower case, without a trailing slash.
    origins: Arc<Vec<String>>,
    pub(super) scheduler: Arc<Scheduler>,
    info: Arc<Value>,
    start: Arc<Map<String, Value>>,
}

impl App {
    /// The handlers' state.
    pub fn new(
        token: String,
        loopback: bool,
        origins: Vec<String>,
        scheduler: Arc<Scheduler>,
        info: Value,
        start: Map<String, Value>,
    ) -> App {
        let origins = origins.iter().map(|o| o.trim_end_matches('/').to_ascii_lowercase()).collect();
        App {
            token: token.into(),
            loopback,
            origins: Arc::new(origins),
            scheduler,
            info: Arc::new(info),
            start: Arc::new(start),
        }
    }

    /// Whether `host` (a `Host` header) is one of the allowed origins' hosts.
    fn proxy_host(&self, host: &str) -> bool {
        let host = host.to_ascii_lowercase();
        self.origins.iter().any(|o| o.split_once("://").map_or(o.as_str(), |(_, h)| h) == host)
    }
}

/// An error answer: the status and `{"error": "one line"}`.
pub fn error(status: u16, message: &str) -> Response {
    let status = StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    let body = json!({ "error": super::one_line(message) }).to_string();
    (status, [(header::CONTENT_TYPE, "application/json")], body).into_response()
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        error(self.status, &self.message)
    }
}

/// Serves `app` on `listener` until `stop` fires.
pub async fn serve(listener: tokio::net::TcpListener, app: App, stop: tokio::sync::oneshot::Receiver<()>) {
    let router = Router::new()
        .route("/", get(page))
        .route("/api/volumes", get(volumes))
        .route("/api/tf", post(tf))
        .route("/api/render", post(render))
        .route("/api/ws", get(websocket))
        .fallback(|| async { error(404, "no such path (see docs/viewer.md)") })
        .method_not_allowed_fallback(|| async { error(405, "this path does not take that method") })
        .with_state(app);
    let listener = super::listen::Capped::new(listener);
    let _ = axum::serve(listener, router)
        .with_graceful_shutdown(async {
            let _ = stop.await;
        })
        .await;
}

/// The worker's loop: the next job, rendered, answered.
pub fn work(renderer: &mut Renderer, scheduler: &Scheduler) {
    while let Some((client, job, drag)) = scheduler.next() {
        let Job { request, dragging, reply } = job;
        match reply {
            // A client that left has dropped its receiver: nothing to do.
            Reply::Tf(tx) => {
                let _ = tx.send(renderer.tf_json(&request));
                scheduler.written(client);
            }
            Reply::Http(tx) => {
                let _ = tx.send(renderer.render(&request, Quality::Still));
                scheduler.written(client);
            }
            Reply::Ws(tx, id) => {
                let t = Instant::now();
                let result = renderer.render(&request, drag.quality(dragging));
                if let (Ok(r), true) = (&result, dragging) {
                    scheduler.tune(client, r.scale, t.elapsed().as_secs_f64());
                }
                // The session marks the frame written once it has sent it.
                if tx.send(Answer { id, dragging, result }).is_err() {
                    scheduler.leave(client);
                }
            }
        }
    }
}

/// The host part of a `Host` header (`name`, `name:port`, `[v6]:port`).
fn host_name(host: &str) -> &str {
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or("");
    }
    host.rsplit_once(':').map_or(host, |(h, p)| if p.bytes().all(|b| b.is_ascii_digit()) { h } else { host })
}

/// Whether a `Host` header names this machine's loopback.
fn loopback_host(host: &str) -> bool {
    let name = host_name(host).to_ascii_lowercase();
    name == "localhost"
        || name.ends_with(".localhost")
        || name.parse::<std::net::IpAddr>().is_ok_and(super::is_loopback)
}

/// The `Host` check of a loopback server (DNS rebinding).
fn check_host(app: &App, headers: &HeaderMap) -> Result<(), Response> {
    if !app.loopback {
        return Ok(());
    }
    match headers.get(header::HOST).and_then(|h| h.to_str().ok()) {
        Some(h) if loopback_host(h) || app.proxy_host(h) => Ok(()),
        Some(_) => Err(error(403, "this server answers only requests addressed to a loopback name (DNS rebinding)")),
        None => Err(error(403, "a request needs a Host header")),
    }
}

/// A query parameter's value, percent-decoded (`+` as a space).
fn query_param(uri: &Uri, name: &str) -> Option<String> {
    let q = uri.query()?;
    q.split('&').find_map(|kv| {
        let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
        (k == name).then(|| percent_encoding::percent_decode_str(&v.replace('+', " ")).decode_utf8_lossy().into_owned())
    })
}

/// Compares in time independent of where the strings differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The `Host` check and the token of an `/api` request.
fn check_api(app: &App, headers: &HeaderMap, uri: &Uri) -> Result<(), Response> {
    check_host(app, headers)?;
    let bearer = headers
        .get(header::AUTHORIZATION)
        .and_then(|h| h.to_str().ok())
        .and_then(|h| h.strip_prefix("Bearer "))
        .map(str::to_string);
    match bearer.or_else(|| query_param(uri, "token")) {
        Some(t) if same(t.as_bytes(), app.token.as_bytes()) => Ok(()),
        Some(_) => Err(error(401, "wrong token")),
        None => Err(error(401, "a token is needed: Authorization: Bearer TOKEN, or ?token=TOKEN")),
    }
}

/// `GET /`: the page (no token: it reads its own from its URL).
async fn page(State(app): State<App>, headers: HeaderMap) -> Response {
    if let Err(r) = check_host(&app, &headers) {
        return r;
    }
    let csp = "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; \
               img-src 'self' blob: data:; connect-src 'self' ws: wss:; base-uri 'none'; form-action 'none'";
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static("text/html; charset=utf-8")),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
            (header::CONTENT_SECURITY_POLICY, HeaderValue::from_static(csp)),
            (header::REFERRER_POLICY, HeaderValue::from_static("no-referrer")),
        ],
        page_text(),
    )
        .into_response()
}

/// The page: the built-in one, or the file `$OCRAY_VIEW_PAGE` names (read
/// at each request; the operator's choice, for working on the page without
/// a rebuild).
fn page_text() -> std::borrow::Cow<'static, str> {
    match std::env::var_os("OCRAY_VIEW_PAGE") {
        Some(p) => std::borrow::Cow::Owned(std::fs::read_to_string(&p).unwrap_or_else(|e| {
            format!(
                "<!doctype html><title>ocray view</title><p>OCRAY_VIEW_PAGE: {}: {e}</p>",
                super::one_line(&p.to_string_lossy()).replace('<', "&lt;")
            )
        })),
        None => std::borrow::Cow::Borrowed(super::PAGE),
    }
}

/// `GET /api/volumes`.
async fn volumes(State(app): State<App>, headers: HeaderMap, uri: Uri) -> Response {
    if let Err(r) = check_api(&app, &headers, &uri) {
        return r;
    }
    ([(header::CONTENT_TYPE, "application/json")], app.info.to_string()).into_response()
}

/// A request's body, at most [`MAX_BODY`] bytes, decoded.
async fn body_request(body: Body) -> Result<request::Request, Response> {
    let bytes = axum::body::to_bytes(body, MAX_BODY)
        .await
        .map_err(|_| error(413, &format!("the request body is over {MAX_BODY} bytes, or was cut off")))?;
    request::decode(&bytes).map_err(|m| error(400, &m))
}

/// Runs `request` on the worker, as a client of its own for this one
/// request (`reply` makes the job's reply from the answer's sender); a
/// 503 when the server has no room for another client.
async fn on_worker<T>(
    app: &App,
    request: request::Request,
    reply: impl FnOnce(tokio::sync::oneshot::Sender<Result<T, ApiError>>) -> Reply,
) -> Result<T, Response> {
    let Some(client) = app.scheduler.join() else {
        return Err(error(503, "the server has as many clients as it takes; try again"));
    };
    // Leaves when the answer came or the client went (this future dropped).
    struct Seat<'a>(&'a Scheduler, u64);
    impl Drop for Seat<'_> {
        fn drop(&mut self) {
            self.0.leave(self.1);
        }
    }
    let _seat = Seat(&app.scheduler, client);
    let (tx, rx) = tokio::sync::oneshot::channel();
    app.scheduler.submit(client, Job { request, dragging: false, reply: reply(tx) });
    match rx.await {
        Ok(Ok(r)) => Ok(r),
        Ok(Err(e)) => Err(e.into_response()),
        Err(_) => Err(error(503, "the server is stopping")),
    }
}

/// `POST /api/render`.
async fn render(State(app): State<App>, headers: HeaderMap, uri: Uri, body: Body) -> Response {
    if let Err(r) = check_api(&app, &headers, &uri) {
        return r;
    }
    let t = Instant::now();
    let request = match body_request(body).await {
        Ok(r) => r,
        Err(r) => return r,
    };
    let decode_ms = t.elapsed().as_secs_f64() * 1e3;
    match on_worker(&app, request, Reply::Http).await {
        Ok(mut r) => {
            if let Some(setup) = r.timings.first_mut() {
                setup.1 += decode_ms;
            }
            let mut resp = (StatusCode::OK, std::mem::take(&mut r.bytes)).into_response();
            let h = resp.headers_mut();
            let put = |h: &mut HeaderMap, k: &'static str, v: String| {
                if let Ok(v) = HeaderValue::from_str(&v) {
                    h.insert(k, v);
                }
            };
            h.insert(header::CONTENT_TYPE, HeaderValue::from_static(r.format.mime()));
            h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
            put(h, "server-timing", r.server_timing());
            put(h, "x-ocray-camera", r.camera.to_string());
            put(h, "access-control-expose-headers", "Server-Timing, X-Ocray-Camera, X-Ocray-Warnings".into());
            if !r.warnings.is_empty() {
                put(h, "x-ocray-warnings", json!(r.warnings).to_string());
            }
            resp
        }
        Err(r) => r,
    }
}

/// `POST /api/tf`: the TF a request's TF keys give, as SPEC JSON.
async fn tf(State(app): State<App>, headers: HeaderMap, uri: Uri, body: Body) -> Response {
    if let Err(r) = check_api(&app, &headers, &uri) {
        return r;
    }
    let bytes = match axum::body::to_bytes(body, MAX_BODY).await {
        Ok(b) => b,
        Err(_) => return error(413, &format!("the request body is over {MAX_BODY} bytes, or was cut off")),
    };
    let fields: Map<String, Value> = match serde_json::from_slice::<Value>(&bytes) {
        Ok(Value::Object(m)) => m,
        Ok(_) => return error(400, "the request must be a JSON object of TF keys"),
        Err(e) => return error(400, &format!("not valid JSON: {e}")),
    };
    const TF_KEYS: [&str; 9] = ["volume", "tf", "tf-name", "tf-rescale", "tf-preset", "window", "level", "lo", "hi"];
    if let Some(k) = fields.keys().find(|k| !TF_KEYS.contains(&k.as_str())) {
        return error(400, &format!("field '{k}' is not a TF key ({})", TF_KEYS.join(", ")));
    }
    let fields = if fields.keys().any(|k| k != "volume") { fields } else { with_start_tf(&app.start, fields) };
    let request = match request::decode_map(&fields) {
        Ok(r) => r,
        Err(m) => return error(400, &m),
    };
    match on_worker(&app, request, Reply::Tf).await {
        Ok(text) => ([(header::CONTENT_TYPE, "application/json")], text).into_response(),
        Err(r) => r,
    }
}

/// `fields` (a volume at most) with the starting view's TF keys.
fn with_start_tf(start: &Map<String, Value>, mut fields: Map<String, Value>) -> Map<String, Value> {
    for k in ["tf", "tf-name", "tf-rescale", "tf-preset", "window", "level", "lo", "hi"] {
        if let Some(v) = start.get(k) {
            fields.insert(k.to_string(), v.clone());
        }
    }
    fields
}

/// `GET /api/ws`: the `Origin` check, then the session.
async fn websocket(State(app): State<App>, req: Request<Body>) -> Response {
    let (mut parts, _) = req.into_parts();
    if let Err(r) = check_api(&app, &parts.headers, &parts.uri) {
        return r;
    }
    if let Some(origin) = parts.headers.get(header::ORIGIN) {
        let host = parts.headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
        let own = [format!("http://{host}"), format!("https://{host}")];
        let allowed = |o: &str| {
            own.iter().any(|x| x.eq_ignore_ascii_case(o)) || app.origins.iter().any(|x| x.eq_ignore_ascii_case(o))
        };
        if !origin.to_str().is_ok_and(allowed) {
            return error(403, "a WebSocket from another site's page is refused (Origin is not this server's)");
        }
    }
    let upgrade = match WebSocketUpgrade::from_request_parts(&mut parts, &app).await {
        Ok(u) => u,
        Err(_) => return error(400, "GET /api/ws must be a WebSocket upgrade"),
    };
    let Some(client) = app.scheduler.join() else {
        return error(503, "the server has as many clients as it takes; try again");
    };
    let scheduler = Arc::clone(&app.scheduler);
    let failed = Arc::clone(&app.scheduler);
    upgrade
        .max_message_size(MAX_BODY)
        .max_frame_size(MAX_BODY)
        .on_failed_upgrade(move |_| failed.leave(client))
        .on_upgrade(move |socket| super::ws::session(socket, scheduler, client))
}
