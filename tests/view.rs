//! `ocray view` end to end, as a separate process: the URL line, the
//! signals' exit codes, the token and the `Host` / `Origin` checks, PNGs
//! byte-identical to `ocray render`, the WebSocket protocol, every bad
//! request a 4xx with `{"error"}` while the server goes on, and a load of
//! 16 clients at once (WebSocket and HTTP mixed) with a disconnecting
//! client and a reader that never reads.

mod common;

use common::TempDir;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::Message;

const BIN: &str = env!("CARGO_BIN_EXE_ocray");
const TOKEN: &str = "t0ken";

fn shared(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared").join(rel).display().to_string()
}

/// A running `ocray view`, killed when dropped.
struct Server {
    child: Child,
    port: u16,
    url: String,
}

impl Server {
    fn start(args: &[&str]) -> Server {
        let mut child = Command::new(BIN)
            .arg("view")
            .args(args)
            .env("OCRAY_TOKEN", TOKEN)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start ocray view");
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout")).read_line(&mut line).expect("the URL line");
        let url =
            line.trim().strip_prefix("ocray view: ").unwrap_or_else(|| panic!("no URL line: {line:?}")).to_string();
        let port = url.split(':').nth(2).and_then(|p| p.split('/').next()).and_then(|p| p.parse().ok()).expect("port");
        Server { child, port, url }
    }

    fn signal(mut self, sig: i32) -> Option<i32> {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as i32, sig) };
        let status = common::wait_or_kill(&mut self.child, Duration::from_secs(20), "ocray view");
        status.code()
    }

    /// The server's peak resident memory, KiB.
    fn peak_kib(&self) -> u64 {
        let s = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap_or_default();
        s.lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.trim().split(' ').next()?.parse().ok())
            .unwrap_or(0)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An HTTP answer.
struct Answer {
    status: u16,
    headers: Vec<(String, String)>,
    body: Vec<u8>,
}

impl Answer {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }

    fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {:?}", String::from_utf8_lossy(&self.body)))
    }
}

/// One HTTP/1.1 request (`Connection: close`), raw: `extra` header lines.
fn http(port: u16, method: &str, path: &str, extra: &[&str], body: &[u8]) -> Answer {
    let mut s = TcpStream::connect(("127.0.0.1", port)).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut head = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\nContent-Length: {}\r\n", body.len());
    if !extra.iter().any(|h| h.to_ascii_lowercase().starts_with("host:")) {
        head.push_str(&format!("Host: 127.0.0.1:{port}\r\n"));
    }
    for h in extra {
        head.push_str(h);
        head.push_str("\r\n");
    }
    head.push_str("\r\n");
    s.write_all(head.as_bytes()).unwrap();
    // A body the server refuses may be cut off by its answer.
    let _ = s.write_all(body);
    let mut raw = vec![];
    let _ = s.read_to_end(&mut raw);
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap_or_else(|| panic!("no answer: {raw:?}"));
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut lines = head.lines();
    let status = lines.next().and_then(|l| l.split(' ').nth(1)).and_then(|c| c.parse().ok()).expect("status");
    let headers =
        lines.filter_map(|l| l.split_once(':')).map(|(k, v)| (k.trim().to_string(), v.trim().to_string())).collect();
    Answer { status, headers, body: raw[split + 4..].to_vec() }
}

fn auth() -> String {
    format!("Authorization: Bearer {TOKEN}")
}

fn post(port: u16, path: &str, body: &Value) -> Answer {
    http(port, "POST", path, &[&auth()], body.to_string().as_bytes())
}

/// `ocray render VOLUME args -o OUT` in `dir`; the PNG's bytes.
fn render_png(dir: &Path, volume: &str, args: &[String]) -> Vec<u8> {
    let out = dir.join("render.png");
    let st = Command::new(BIN)
        .arg("render")
        .arg(volume)
        .args(args)
        .arg("-o")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .status()
        .unwrap();
    assert!(st.success(), "ocray render {args:?}");
    std::fs::read(out).unwrap()
}

/// A WebSocket client of the server.
type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

fn ws(port: u16) -> Ws {
    let (socket, _) = tungstenite::connect(format!("ws://127.0.0.1:{port}/api/ws?token={TOKEN}")).expect("ws connect");
    socket
}

/// The next answer on a session: its header and image (no image for an error).
fn next_frame(socket: &mut Ws) -> (Value, Option<Vec<u8>>) {
    loop {
        match socket.read().expect("ws read") {
            Message::Text(t) => {
                let h: Value = serde_json::from_str(t.as_str()).unwrap();
                if h.get("error").is_some() {
                    return (h, None);
                }
                match socket.read().expect("ws image") {
                    Message::Binary(b) => return (h, Some(b.to_vec())),
                    other => panic!("expected the image, got {other:?}"),
                }
            }
            Message::Ping(_) | Message::Pong(_) => continue,
            other => panic!("unexpected {other:?}"),
        }
    }
}

fn send_state(socket: &mut Ws, id: u64, dragging: bool, state: &Value) {
    socket.send(Message::text(json!({"id": id, "dragging": dragging, "state": state}).to_string())).unwrap();
}

const HEAD: &str = "headsq_64x64x93_uint16.raw";

#[test]
fn the_url_line_and_the_signals() {
    let vol = shared(&format!("data/{HEAD}"));
    let s = Server::start(&[&vol, "--port", "0"]);
    assert!(s.url.starts_with("http://127.0.0.1:") && s.url.ends_with(&format!("/?token={TOKEN}")), "{}", s.url);
    assert_eq!(s.signal(libc::SIGTERM), Some(143));
    let s = Server::start(&[&vol]);
    assert_eq!(s.signal(libc::SIGINT), Some(130));
    // A port in use, an address that is not this machine's, a bad host: exit 2, one line.
    let busy = Server::start(&[&vol]);
    let port = busy.port.to_string();
    for args in [
        vec![vol.as_str(), "--port", &port],
        vec![vol.as_str(), "--host", "192.0.2.1"],
        vec![vol.as_str(), "--host", "nowhere"],
    ] {
        let out = Command::new(BIN).arg("view").args(&args).stdin(Stdio::null()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(out.stdout.is_empty());
    }
    // A bad starting view is refused before it serves.
    let out = Command::new(BIN).args(["view", &vol, "--view-dir=1,2"]).stdin(Stdio::null()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_non_loopback_address_warns_that_the_token_is_the_only_protection() {
    let vol = shared(&format!("data/{HEAD}"));
    let mut child = Command::new(BIN)
        .args(["view", &vol, "--host", "0.0.0.0", "--token", TOKEN])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert!(line.starts_with("ocray view: http://0.0.0.0:"), "{line}");
    let mut err = String::new();
    BufReader::new(child.stderr.take().unwrap()).read_line(&mut err).unwrap();
    assert!(err.contains("the token is the only protection"), "{err}");
    let _ = child.kill();
    let _ = child.wait();
}

/// A WebSocket upgrade of `/api/ws` with the token and `Origin: origin`.
fn upgrade_from(p: u16, origin: &str) -> tungstenite::http::Request<()> {
    tungstenite::http::Request::builder()
        .uri(format!("ws://127.0.0.1:{p}/api/ws?token={TOKEN}"))
        .header("Host", format!("127.0.0.1:{p}"))
        .header("Origin", origin)
        .header("Connection", "Upgrade")
        .header("Upgrade", "websocket")
        .header("Sec-WebSocket-Version", "13")
        .header("Sec-WebSocket-Key", tungstenite::handshake::client::generate_key())
        .body(())
        .unwrap()
}

#[test]
fn the_token_the_host_and_the_origin_are_checked() {
    let s = Server::start(&[&shared(&format!("data/{HEAD}"))]);
    let p = s.port;
    assert_eq!(http(p, "GET", "/", &[], b"").status, 200, "the page needs no token");
    let none = http(p, "GET", "/api/volumes", &[], b"");
    assert_eq!(none.status, 401);
    assert!(none.json()["error"].as_str().unwrap().contains("token"));
    assert_eq!(http(p, "GET", "/api/volumes", &["Authorization: Bearer wrong"], b"").status, 401);
    assert_eq!(http(p, "GET", "/api/volumes?token=wrong", &[], b"").status, 401);
    assert_eq!(http(p, "GET", &format!("/api/volumes?token={TOKEN}"), &[], b"").status, 200);
    let v = http(p, "GET", "/api/volumes", &[&auth()], b"").json();
    let vol = &v["volumes"][0];
    assert_eq!(vol["dims"], json!([64, 64, 93]));
    assert_eq!(vol["type"], "u16");
    assert_eq!(vol["histogram"].as_array().unwrap().len(), 256);
    let total: u64 = vol["histogram"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap()).sum();
    assert_eq!(total, 64 * 64 * 93);
    assert!(v["presets"].as_array().unwrap().iter().any(|p| p["name"] == "ct-bone"));
    // DNS rebinding: another name for this address.
    let mut s2 = TcpStream::connect(("127.0.0.1", p)).unwrap();
    s2.write_all(
        format!("GET /api/volumes?token={TOKEN} HTTP/1.1\r\nHost: evil.example:{p}\r\nConnection: close\r\n\r\n")
            .as_bytes(),
    )
    .unwrap();
    let mut raw = String::new();
    s2.read_to_string(&mut raw).unwrap();
    assert!(raw.starts_with("HTTP/1.1 403"), "{raw}");
    assert_eq!(http(p, "GET", "/", &["Host: localhost.evil.example"], b"").status, 403);
    // A WebSocket from another site's page, and from the page's own.
    match tungstenite::connect(upgrade_from(p, "http://evil.example")) {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status(), 403),
        other => panic!("a foreign Origin was let in: {:?}", other.map(|_| ())),
    }
    let own = upgrade_from(p, &format!("http://127.0.0.1:{p}"));
    assert!(tungstenite::connect(own).is_ok(), "the page's own origin");
}

#[test]
fn pngs_are_byte_identical_to_ocray_render() {
    let dir = TempDir::new("view-png");
    let vol = shared(&format!("data/{HEAD}"));
    let s = Server::start(&[&vol]);
    let tf: Value = serde_json::from_str(&std::fs::read_to_string(shared("peers/tfs/brain.json")).unwrap()).unwrap();
    std::fs::write(dir.0.join("tf.json"), tf.to_string()).unwrap();
    let tf_arg = format!("--tf={}", dir.0.join("tf.json").display());
    let cases: Vec<(Value, Vec<String>)> = vec![
        (json!({}), vec![]),
        (
            json!({"tf-preset": "ct-bone", "N": 3, "correction": "classic", "view": "-y"}),
            vec![
                "--tf-preset=ct-bone".into(),
                "-N".into(),
                "3".into(),
                "--correction=classic".into(),
                "--view=-y".into(),
            ],
        ),
        (
            json!({"tf": tf, "view-dir": [1, 0.6, 2], "N": 2, "shading": false}),
            vec![tf_arg.clone(), "--view-dir=1,0.6,2".into(), "-N".into(), "2".into(), "--shading=off".into()],
        ),
        (
            json!({"tf": tf, "projection": "perspective", "view-dir": "-1,0.3,0.5", "fov": 40, "background": [0.2, 0.3, 0.4]}),
            vec![
                tf_arg.clone(),
                "--projection=perspective".into(),
                "--view-dir=-1,0.3,0.5".into(),
                "--fov=40".into(),
                "--background=0.2,0.3,0.4".into(),
            ],
        ),
        (
            json!({"tf-preset": "ct-bone", "crop": [5, 50, 0, 63, 10, 80], "clip": [30, 30, 40, 1, 0, 0], "rgba": true}),
            vec![
                "--tf-preset=ct-bone".into(),
                "--crop=5,50,0,63,10,80".into(),
                "--clip=30,30,40,1,0,0".into(),
                "--rgba".into(),
            ],
        ),
        (
            json!({"tf": tf, "blend": "mip", "view-dir": [0.2, 1, 0.1], "png16": true, "size": [50, 70]}),
            vec![
                tf_arg.clone(),
                "--blend=mip".into(),
                "--view-dir=0.2,1,0.1".into(),
                "--png16".into(),
                "--size=50,70".into(),
            ],
        ),
        (
            json!({"window": 800, "level": 1200, "view": "+x", "N": 4, "correction": "ctf"}),
            vec![
                "--window=800".into(),
                "--level=1200".into(),
                "--view=+x".into(),
                "-N".into(),
                "4".into(),
                "--correction=ctf".into(),
            ],
        ),
    ];
    for (req, args) in &cases {
        let a = post(s.port, "/api/render", req);
        assert_eq!(a.status, 200, "{req}: {}", String::from_utf8_lossy(&a.body));
        assert_eq!(a.header("content-type"), Some("image/png"));
        let want = render_png(&dir.0, &vol, args);
        assert!(a.body == want, "{req}: the served PNG differs from ocray render {args:?}");
        let timing = a.header("server-timing").expect("Server-Timing");
        for stage in ["setup;dur=", "render;dur=", "march;dur=", "encode;dur="] {
            assert!(timing.contains(stage), "{timing}");
        }
        let cam: Value = serde_json::from_str(a.header("x-ocray-camera").expect("X-Ocray-Camera")).unwrap();
        assert!(cam["size"].is_array() && cam["direction"].is_array(), "{cam}");
    }
    // The camera reported reproduces the still (as render --json's does).
    let a = post(s.port, "/api/render", &json!({"tf-preset": "ct-bone", "view-dir": [1, 0.6, 2]}));
    let cam: Value = serde_json::from_str(a.header("x-ocray-camera").unwrap()).unwrap();
    let v3 = |v: &Value| v.as_array().unwrap().iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
    let args = vec![
        "--tf-preset=ct-bone".to_string(),
        format!("--view-dir={}", v3(&cam["direction"])),
        format!("--up={}", v3(&cam["up"])),
        format!("--size={}", v3(&cam["size"])),
        format!("--pixel-spacing={}", cam["pixel_spacing"][0]),
    ];
    assert!(a.body == render_png(&dir.0, &vol, &args), "the camera's options give another image");
    // JPEG and .npy answers.
    let j = post(s.port, "/api/render", &json!({"format": "jpeg", "quality": 50}));
    assert_eq!((j.status, j.header("content-type")), (200, Some("image/jpeg")));
    assert_eq!(&j.body[..2], &[0xff, 0xd8]);
    let n = post(s.port, "/api/render", &json!({"format": "npy"}));
    assert_eq!(&n.body[..6], b"\x93NUMPY");
    // The TF of a request, as SPEC JSON that reads back.
    let t = post(s.port, "/api/tf", &json!({"tf-preset": "ct-bone"}));
    assert_eq!(t.status, 200);
    assert!(t.json()["points"].as_array().is_some_and(|p| p.len() >= 2));
}

#[test]
fn bad_requests_are_4xx_with_one_line_and_the_server_goes_on() {
    let s = Server::start(&[&shared(&format!("data/{HEAD}"))]);
    let p = s.port;
    let bodies: Vec<(&[u8], u16, &str)> = vec![
        (b"{", 400, "not valid JSON"),
        (b"[]", 400, "JSON object"),
        (br#"{"colour": 1}"#, 400, "unknown field"),
        (br#"{"volume": "9"}"#, 400, "unknown volume"),
        (br#"{"output": "/etc/passwd"}"#, 400, "writes no file"),
        (br#"{"tf": "/etc/passwd"}"#, 400, "not a file name"),
        (br#"{"backend": "vulkan"}"#, 400, "belongs to the server"),
        (br#"{"dims": [1, 1, 1]}"#, 400, "load option"),
        (br#"{"N": [1, 2]}"#, 400, "one request is one image"),
        (br#"{"N": 65}"#, 400, "at most 64"),
        (br#"{"size": [5000, 5000]}"#, 400, "at most 4096"),
        (br#"{"pixel-spacing": 0.0001}"#, 400, "at most 4096"),
        (br#"{"view-dir": [0, 0, 0]}"#, 400, ""),
        (br#"{"tf": {"points": [[0.5, 1, 1, 1, 2]]}}"#, 400, "tf:"),
        (br#"{"tf-preset": "nothing"}"#, 400, "nothing"),
        (br#"{"correction": "magic"}"#, 400, "magic"),
        (br#"{"crop": [9, 1, 0, 5, 0, 5]}"#, 400, "crop"),
    ];
    for (body, status, needle) in &bodies {
        let a = http(p, "POST", "/api/render", &[&auth()], body);
        let text = String::from_utf8_lossy(body);
        assert_eq!(a.status, *status, "{text}: {}", String::from_utf8_lossy(&a.body));
        let e = a.json()["error"].as_str().unwrap_or_else(|| panic!("{text}: no error line")).to_string();
        assert!(e.contains(needle) && !e.contains('\n'), "{text}: {e}");
    }
    let big = vec![b' '; (1 << 20) + 10];
    let a = http(p, "POST", "/api/render", &[&auth()], &big);
    assert_eq!(a.status, 413);
    assert!(a.json()["error"].is_string());
    assert_eq!(http(p, "GET", "/nothing", &[&auth()], b"").status, 404);
    assert_eq!(http(p, "PUT", "/api/render", &[&auth()], b"{}").status, 405);
    assert_eq!(http(p, "GET", "/api/ws", &[&auth()], b"").status, 400);
    // Bad WebSocket messages: an error each, the session goes on.
    let mut w = ws(p);
    w.send(Message::text("{")).unwrap();
    assert!(next_frame(&mut w).0["error"].as_str().unwrap().contains("JSON"));
    w.send(Message::binary(vec![1u8, 2, 3])).unwrap();
    assert!(next_frame(&mut w).0["error"].is_string());
    send_state(&mut w, 5, false, &json!({"bogus": 1}));
    let (h, img) = next_frame(&mut w);
    assert_eq!((h["id"].as_u64(), img.is_none()), (Some(5), true));
    send_state(&mut w, 6, false, &json!({}));
    let (h, img) = next_frame(&mut w);
    assert_eq!((h["id"].as_u64(), h["format"].as_str()), (Some(6), Some("png")));
    assert!(img.is_some());
    send_state(&mut w, 6, false, &json!({}));
    assert!(next_frame(&mut w).0["error"].as_str().unwrap().contains("increase"));
    // Still serving.
    assert_eq!(post(p, "/api/render", &json!({})).status, 200);
}

#[test]
fn the_websocket_answers_reduced_frames_while_dragging_and_the_still_after() {
    let s = Server::start(&[&shared(&format!("data/{HEAD}"))]);
    let mut w = ws(s.port);
    let state = json!({"tf-preset": "ct-bone", "view-dir": [1, 0.6, 2]});
    let still = post(s.port, "/api/render", &state);
    let cam: Value = serde_json::from_str(still.header("x-ocray-camera").unwrap()).unwrap();
    let (sw, sh) = (cam["size"][0].as_u64().unwrap(), cam["size"][1].as_u64().unwrap());
    send_state(&mut w, 1, true, &state);
    let (h, img) = next_frame(&mut w);
    assert_eq!(h["format"], "jpeg");
    assert!(h["dragging"].as_bool().unwrap());
    let (fw, fh) = (h["width"].as_u64().unwrap(), h["height"].as_u64().unwrap());
    assert!(fw * 2 >= sw && fh * 2 >= sh && fw <= sw && fh <= sh, "{fw}x{fh} of {sw}x{sh}");
    assert_eq!(&img.unwrap()[..2], &[0xff, 0xd8]);
    for k in ["setup", "render", "encode"] {
        assert!(h["timings"][k].is_number(), "{h}");
    }
    send_state(&mut w, 2, false, &state);
    let (h, img) = next_frame(&mut w);
    assert_eq!((h["id"].as_u64(), h["format"].as_str(), h["scale"].as_f64()), (Some(2), Some("png"), Some(1.0)));
    assert!(img.unwrap() == still.body, "the WebSocket's still is /api/render's PNG");
    assert_eq!(h["camera"], cam);
}

/// What one load client saw.
#[derive(Debug, Default)]
struct Seen {
    frames: usize,
    errors: Vec<String>,
    out_of_order: usize,
    last_sent: u64,
    last_answered: u64,
}

#[test]
fn sixteen_clients_at_once_are_all_served_in_order_and_none_loses_its_latest_state() {
    let vol = shared("data/engine_256x256x128_uint8.raw");
    let s = Server::start(&[&vol, "--tf-preset", "engine", "--view-dir=1,0.6,2"]);
    let p = s.port;
    // The resident memory with the volume loaded and the backend warm.
    assert_eq!(post(p, "/api/render", &json!({"tf-preset": "engine", "view-dir": [1, 0.6, 2]})).status, 200);
    let base_kib = s.peak_kib();
    let run = Duration::from_secs(10);
    let t0 = Instant::now();
    // A client that leaves mid-frame, and one that never reads its frames.
    let mut gone = ws(p);
    send_state(&mut gone, 1, false, &json!({"tf-preset": "engine", "N": 4}));
    drop(gone);
    let mut deaf = ws(p);
    for id in 1..=20 {
        send_state(&mut deaf, id, id % 2 == 0, &json!({"tf-preset": "engine", "azimuth": id * 7, "elevation": 10}));
    }
    let clients: Vec<_> = (0..16)
        .map(|c| {
            std::thread::spawn(move || {
                let mut seen = Seen::default();
                let state =
                    |k: u64| json!({"tf-preset": "engine", "azimuth": (c as u64 * 20 + k * 3) % 360, "elevation": 20});
                if c % 2 == 0 {
                    let mut w = ws(p);
                    if let tungstenite::stream::MaybeTlsStream::Plain(t) = w.get_mut() {
                        t.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
                    }
                    let mut id = 0;
                    let mut waiting = 0usize;
                    while t0.elapsed() < run {
                        // Send faster than frames come: older states are dropped.
                        for _ in 0..3 {
                            id += 1;
                            send_state(&mut w, id, true, &state(id));
                            waiting += 1;
                        }
                        let (h, img) = next_frame(&mut w);
                        let got = h["id"].as_u64().unwrap_or(0);
                        match h.get("error") {
                            Some(e) => seen.errors.push(e.to_string()),
                            None => {
                                assert!(img.is_some());
                                seen.frames += 1;
                            }
                        }
                        if got <= seen.last_answered {
                            seen.out_of_order += 1;
                        }
                        seen.last_answered = got;
                        waiting = waiting.saturating_sub(1);
                        std::thread::sleep(Duration::from_millis(5));
                    }
                    // The latest state, a still: it must be answered.
                    id += 1;
                    send_state(&mut w, id, false, &state(id));
                    seen.last_sent = id;
                    let deadline = Instant::now() + Duration::from_secs(60);
                    while seen.last_answered < id && Instant::now() < deadline {
                        let (h, _) = next_frame(&mut w);
                        let got = h["id"].as_u64().unwrap_or(0);
                        if got <= seen.last_answered {
                            seen.out_of_order += 1;
                        }
                        seen.last_answered = got;
                        if h.get("error").is_some() {
                            seen.errors.push(h.to_string());
                        }
                    }
                    let _ = waiting;
                } else {
                    let mut k = 0;
                    while t0.elapsed() < run {
                        k += 1;
                        let a = post(p, "/api/render", &state(k));
                        if a.status == 200 && a.body.starts_with(b"\x89PNG") {
                            seen.frames += 1;
                        } else {
                            seen.errors.push(format!("{}: {}", a.status, String::from_utf8_lossy(&a.body)));
                        }
                    }
                    seen.last_sent = k;
                    seen.last_answered = k;
                }
                seen
            })
        })
        .collect();
    let seen: Vec<Seen> = clients.into_iter().map(|c| c.join().expect("a client panicked")).collect();
    let peak_kib = s.peak_kib();
    for (c, s) in seen.iter().enumerate() {
        assert!(s.errors.is_empty(), "client {c}: {:?}", s.errors);
        assert!(s.frames >= 1, "client {c} was never served: {s:?}");
        assert_eq!(s.out_of_order, 0, "client {c}: frames out of order");
        assert_eq!(s.last_answered, s.last_sent, "client {c} lost its latest state");
    }
    // Within the stated caps: 64 MiB per client over the volume and the warm backend.
    let clients = 18;
    assert!(peak_kib <= base_kib + clients * 64 * 1024, "peak {peak_kib} KiB over {base_kib} KiB");
    eprintln!(
        "load: {} frames to 16 clients in {:.1} s; resident {} -> {} MiB",
        seen.iter().map(|s| s.frames).sum::<usize>(),
        t0.elapsed().as_secs_f64(),
        base_kib / 1024,
        peak_kib / 1024
    );
    // The deaf client held one frame at most; the server still answers.
    drop(deaf);
    assert_eq!(post(p, "/api/render", &json!({"tf-preset": "engine"})).status, 200);
}

#[test]
fn the_vulkan_backend_serves_ocray_render_s_pngs_with_its_gpu_timestamps() {
    let dir = TempDir::new("view-vulkan");
    let vol = shared(&format!("data/{HEAD}"));
    let s = Server::start(&[&vol, "--backend", "vulkan", "--validate"]);
    for (req, args) in [
        (json!({"tf-preset": "ct-bone", "N": 2}), vec!["--tf-preset=ct-bone", "-N", "2"]),
        (
            json!({"tf-preset": "ct-bone", "view-dir": [1, 0.6, 2], "correction": "classic"}),
            vec!["--tf-preset=ct-bone", "--view-dir=1,0.6,2", "--correction=classic"],
        ),
    ] {
        let a = post(s.port, "/api/render", &req);
        assert_eq!(a.status, 200, "{req}: {}", String::from_utf8_lossy(&a.body));
        let mut args: Vec<String> = args.into_iter().map(String::from).collect();
        args.extend(["--backend".into(), "vulkan".into(), "--validate".into()]);
        assert!(a.body == render_png(&dir.0, &vol, &args), "{req}: not ocray render --backend vulkan's PNG");
        let timing = a.header("server-timing").unwrap();
        assert!(timing.contains("gpu-") && timing.contains("render;dur="), "{timing}");
    }
}
