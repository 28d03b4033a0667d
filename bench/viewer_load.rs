//! `ocray-viewer-load`: a load generator for `ocray view` (bench/viewer.sh).
//! C clients, each a WebSocket session that sends a state, waits for its
//! frame and decodes the image (a page's round trip), turning the volume
//! a few degrees per state, for S seconds; or HTTP clients posting
//! `/api/render`. Prints one JSON line: per client the frames, frames per
//! second and the round trip's median and 99th percentile, with the
//! frames' mean size and the server's reported stage times.

use clap::Parser;
use serde_json::{json, Map, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use tungstenite::Message;

#[derive(Parser)]
#[command(name = "ocray-viewer-load")]
struct Args {
    /// The URL `ocray view` printed (with its token).
    url: String,
    /// Clients at once.
    #[arg(long, default_value = "1")]
    clients: usize,
    /// Seconds to run.
    #[arg(long, default_value = "10")]
    seconds: f64,
    /// The render keys of every state (JSON object); the azimuth turns.
    #[arg(long, default_value = "{}")]
    state: String,
    /// drag (reduced frames), still (full-quality PNGs over the WebSocket) or http (POST /api/render).
    #[arg(long, default_value = "drag")]
    mode: String,
}

/// What one client measured.
#[derive(Default)]
struct Client {
    rtt: Vec<f64>,
    pixels: Vec<(u64, u64)>,
    timings: Vec<Map<String, Value>>,
    errors: Vec<String>,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The state for frame `k` of client `c`: the base keys, turned.
fn state(base: &Map<String, Value>, c: usize, k: usize) -> Value {
    let mut s = base.clone();
    s.remove("view-dir");
    s.insert("azimuth".into(), json!(((c * 37 + k * 3) % 360) as f64));
    s.insert("elevation".into(), json!(25.0));
    Value::Object(s)
}

fn ws_client(host: &str, token: &str, base: &Map<String, Value>, c: usize, until: Instant, dragging: bool) -> Client {
    let mut out = Client::default();
    let (mut ws, _) = match tungstenite::connect(format!("ws://{host}/api/ws?token={token}")) {
        Ok(s) => s,
        Err(e) => {
            out.errors.push(format!("connect: {e}"));
            return out;
        }
    };
    let mut k = 0;
    while Instant::now() < until {
        k += 1;
        let t = Instant::now();
        let msg = json!({"id": k, "dragging": dragging, "state": state(base, c, k)});
        if let Err(e) = ws.send(Message::text(msg.to_string())) {
            out.errors.push(e.to_string());
            break;
        }
        let header: Value = loop {
            match ws.read() {
                Ok(Message::Text(t)) => break serde_json::from_str(t.as_str()).unwrap_or(Value::Null),
                Ok(Message::Ping(_)) | Ok(Message::Pong(_)) => continue,
                Ok(other) => break json!({"error": format!("unexpected {other:?}")}),
                Err(e) => break json!({"error": e.to_string()}),
            }
        };
        if let Some(e) = header.get("error") {
            out.errors.push(e.to_string());
            break;
        }
        let bytes = match ws.read() {
            Ok(Message::Binary(b)) => b,
            other => {
                out.errors.push(format!("expected the image: {other:?}"));
                break;
            }
        };
        // Decoded, as the page shows it.
        if let Err(e) = image::load_from_memory(&bytes) {
            out.errors.push(format!("undecodable frame: {e}"));
            break;
        }
        out.rtt.push(t.elapsed().as_secs_f64() * 1e3);
        out.pixels.push((header["width"].as_u64().unwrap_or(0), header["height"].as_u64().unwrap_or(0)));
        if let Some(t) = header["timings"].as_object() {
            out.timings.push(t.clone());
        }
    }
    out
}

fn http_client(host: &str, token: &str, base: &Map<String, Value>, c: usize, until: Instant) -> Client {
    let mut out = Client::default();
    let mut k = 0;
    while Instant::now() < until {
        k += 1;
        let t = Instant::now();
        let body = state(base, c, k).to_string();
        let reply = (|| -> std::io::Result<Vec<u8>> {
            let mut s = TcpStream::connect(host)?;
            write!(
                s,
                "POST /api/render HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {token}\r\nConnection: close\r\nContent-Length: {}\r\n\r\n{body}",
                body.len()
            )?;
            let mut raw = vec![];
            s.read_to_end(&mut raw)?;
            Ok(raw)
        })();
        match reply {
            Ok(raw) if raw.starts_with(b"HTTP/1.1 200") => {
                let at = raw.windows(4).position(|w| w == b"\r\n\r\n").map_or(0, |p| p + 4);
                match image::load_from_memory(&raw[at..]) {
                    Ok(img) => out.pixels.push((u64::from(img.width()), u64::from(img.height()))),
                    Err(e) => out.errors.push(format!("undecodable: {e}")),
                }
                out.rtt.push(t.elapsed().as_secs_f64() * 1e3);
            }
            Ok(raw) => out.errors.push(String::from_utf8_lossy(&raw[..raw.len().min(300)]).into_owned()),
            Err(e) => out.errors.push(e.to_string()),
        }
    }
    out
}

fn main() -> ExitCode {
    let a = Args::parse();
    let Some(rest) = a.url.strip_prefix("http://") else {
        eprintln!("ocray-viewer-load: the URL must be http://HOST:PORT/?token=T");
        return ExitCode::from(2);
    };
    let (host, token) = match rest.split_once("/?token=") {
        Some((h, t)) => (h.to_string(), t.to_string()),
        None => {
            eprintln!("ocray-viewer-load: the URL has no ?token=");
            return ExitCode::from(2);
        }
    };
    let base: Map<String, Value> = match serde_json::from_str(&a.state) {
        Ok(Value::Object(m)) => m,
        _ => {
            eprintln!("ocray-viewer-load: --state must be a JSON object");
            return ExitCode::from(2);
        }
    };
    let until = Instant::now() + Duration::from_secs_f64(a.seconds);
    let start = Instant::now();
    let threads: Vec<_> = (0..a.clients)
        .map(|c| {
            let (host, token, base, mode) = (host.clone(), token.clone(), base.clone(), a.mode.clone());
            std::thread::spawn(move || match mode.as_str() {
                "http" => http_client(&host, &token, &base, c, until),
                m => ws_client(&host, &token, &base, c, until, m == "drag"),
            })
        })
        .collect();
    let clients: Vec<Client> = threads.into_iter().map(|t| t.join().unwrap_or_default()).collect();
    let secs = start.elapsed().as_secs_f64();
    let per: Vec<Value> = clients
        .into_iter()
        .map(|mut c| {
            let n = c.rtt.len();
            let mean = |f: fn(&(u64, u64)) -> u64| c.pixels.iter().map(f).sum::<u64>() as f64 / n.max(1) as f64;
            let stage = |k: &str| {
                let v: Vec<f64> = c.timings.iter().filter_map(|t| t.get(k).and_then(Value::as_f64)).collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            };
            json!({
                "frames": n,
                "fps": n as f64 / secs,
                "rtt_median_ms": percentile(&mut c.rtt, 0.5),
                "rtt_p99_ms": percentile(&mut c.rtt, 0.99),
                "mean_width": mean(|p| p.0),
                "mean_height": mean(|p| p.1),
                "render_ms": stage("render"),
                "encode_ms": stage("encode"),
                "errors": c.errors,
            })
        })
        .collect();
    println!("{}", json!({"mode": a.mode, "clients": a.clients, "seconds": secs, "per_client": per}));
    ExitCode::SUCCESS
}
