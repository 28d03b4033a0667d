//! One WebSocket session: the client's states in, its frames out (a text
//! header, then the image as one binary message), each state replacing
//! the one still waiting.

use super::request;
use super::schedule::{Answer, Job, Reply, Scheduler};
use axum::extract::ws::{Message, WebSocket};
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long one message may take to write before the client counts as gone.
const WRITE_LIMIT: Duration = Duration::from_secs(30);
/// How often an idle session is pinged.
const PING_EVERY: Duration = Duration::from_secs(20);
/// Silence after which a session is closed (a dead socket).
const SILENCE_LIMIT: Duration = Duration::from_secs(70);

/// A client's state message: `{"id": n, "dragging": bool, "state": {...}}`.
fn parse_state(text: &str) -> Result<(u64, bool, request::Request), (Option<u64>, String)> {
    let v: Value = serde_json::from_str(text).map_err(|e| (None, format!("not valid JSON: {e}")))?;
    let Value::Object(m) = v else {
        return Err((None, "a message must be {\"id\": n, \"dragging\": bool, \"state\": {...}}".into()));
    };
    let id = m.get("id").and_then(Value::as_u64);
    let fail = |msg: String| (id, msg);
    if let Some(k) = m.keys().find(|k| !["id", "dragging", "state"].contains(&k.as_str())) {
        return Err(fail(format!("unknown field '{k}' (a message has id, dragging and state)")));
    }
    let id = id.ok_or_else(|| fail("field 'id' must be a whole number".into()))?;
    let dragging = match m.get("dragging") {
        None => false,
        Some(Value::Bool(b)) => *b,
        Some(_) => return Err(fail("field 'dragging' takes true or false".into())),
    };
    let state = match m.get("state") {
        Some(Value::Object(s)) => s,
        _ => return Err(fail("field 'state' must be an object of render keys".into())),
    };
    let req = request::decode_map(state).map_err(fail)?;
    Ok((id, dragging, req))
}

/// Sends one message within [`WRITE_LIMIT`]; false if the client is gone.
async fn send(socket: &mut WebSocket, msg: Message) -> bool {
    matches!(tokio::time::timeout(WRITE_LIMIT, socket.send(msg)).await, Ok(Ok(())))
}

/// An error answer to state `id`.
fn error_text(id: Option<u64>, message: &str) -> Message {
    Message::Text(json!({"id": id, "error": super::one_line(message)}).to_string().into())
}

/// Sends one answer: the header and the image, or the error.
async fn send_answer(socket: &mut WebSocket, a: Answer) -> bool {
    match a.result {
        Ok(r) => {
            let header = json!({
                "id": a.id,
                "format": r.format.name(),
                "width": r.width,
                "height": r.height,
                "scale": r.scale,
                "dragging": a.dragging,
                "timings": r.timings_json(),
                "camera": r.camera,
                "warnings": r.warnings,
            });
            send(socket, Message::Text(header.to_string().into())).await
                && send(socket, Message::Binary(r.bytes.into())).await
        }
        Err(e) => send(socket, error_text(Some(a.id), &e.message)).await,
    }
}

/// Runs the session of `client` (already joined) until it closes.
pub async fn session(mut socket: WebSocket, scheduler: Arc<Scheduler>, client: u64) {
    struct Seat(Arc<Scheduler>, u64);
    impl Drop for Seat {
        fn drop(&mut self) {
            self.0.leave(self.1);
        }
    }
    let seat = Seat(scheduler, client);
    let scheduler = &seat.0;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<Answer>();
    let mut last_id: Option<u64> = None;
    let mut heard = Instant::now();
    let mut ticker = tokio::time::interval(PING_EVERY);
    ticker.tick().await;
    loop {
        tokio::select! {
            msg = socket.recv() => {
                heard = Instant::now();
                let reply = match msg {
                    None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                    Some(Ok(Message::Text(text))) => match parse_state(text.as_str()) {
                        Ok((id, _, _)) if last_id.is_some_and(|l| id <= l) => {
                            Some(error_text(Some(id), "ids must increase from one state to the next"))
                        }
                        Ok((id, dragging, request)) => {
                            last_id = Some(id);
                            scheduler.submit(client, Job { request, dragging, reply: Reply::Ws(tx.clone(), id) });
                            None
                        }
                        Err((id, m)) => Some(error_text(id, &m)),
                    },
                    Some(Ok(Message::Binary(_))) => Some(error_text(None, "send states as text messages")),
                    Some(Ok(_)) => None,
                };
                if let Some(m) = reply {
                    if !send(&mut socket, m).await {
                        break;
                    }
                }
            }
            Some(answer) = rx.recv() => {
                let ok = send_answer(&mut socket, answer).await;
                scheduler.written(client);
                if !ok {
                    break;
                }
            }
            _ = ticker.tick() => {
                if heard.elapsed() > SILENCE_LIMIT || !send(&mut socket, Message::Ping(Vec::new().into())).await {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_are_checked() {
        let (id, dragging, r) = parse_state(r#"{"id": 3, "dragging": true, "state": {"N": 2}}"#).unwrap();
        assert_eq!((id, dragging, r.render.oversample), (3, true, Some(2)));
        assert_eq!(parse_state(r#"{"id": 4, "state": {"bogus": 1}}"#).unwrap_err().0, Some(4));
        assert!(parse_state(r#"{"state": {}}"#).unwrap_err().1.contains("'id'"));
        assert!(parse_state(r#"{"id": 1, "state": {}, "x": 0}"#).unwrap_err().1.contains("unknown field 'x'"));
        assert!(parse_state("[").unwrap_err().1.contains("JSON"));
    }
}
