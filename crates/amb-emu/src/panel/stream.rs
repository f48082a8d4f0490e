//! The stream: the loop's decimated rows, from its ring to every WebSocket client.
//!
//! One task ([`pump`]) empties the loop's ring every [`POLL`] into a batch and broadcasts it
//! (tokio's broadcast channel: a client that falls [`BATCHES`] batches behind skips them).
//! Each client task gathers the batches between two of its messages (its `rate`) and sends
//! them as one JSON message; the rows it skipped are counted in the next message's `lost`,
//! from the gap in the rows' sequence numbers. A client that does not take a message within
//! the send timeout is dropped.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{Message, WebSocket};
use rtrb::Consumer;
use tokio::sync::broadcast::error::RecvError;

use super::Shared;
use crate::runtime::writer::TelemetryRow;

/// How often the pump empties the loop's ring.
pub const POLL: Duration = Duration::from_millis(10);

/// Batches the broadcast keeps for a slow client (≈ 0.64 s of rows).
pub const BATCHES: usize = 64;

/// Most messages per second a client may ask for.
pub const MAX_RATE: u32 = 60;

/// Rows a client holds between two messages at most (older ones are lost, and counted).
const MAX_PENDING_ROWS: usize = 4096;

/// Rows popped from the loop's ring in one poll: `seq` is the index of the first among every
/// row the pump has taken.
#[derive(Debug)]
pub struct Batch {
    pub seq: u64,
    pub rows: Vec<Vec<f64>>,
}

/// Empties `feed` every [`POLL`] into batches for the clients, until the run ends.
pub async fn pump(shared: Arc<Shared>, mut feed: Consumer<TelemetryRow>) {
    let mut seq = 0u64;
    let mut tick = tokio::time::interval(POLL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let mut rows = Vec::new();
        while let Ok(r) = feed.pop() {
            rows.push(r.values[..r.len as usize].to_vec());
        }
        if !rows.is_empty() {
            let n = rows.len() as u64;
            // No receiver is not an error: nobody watches.
            let _ = shared.rows.send(Arc::new(Batch { seq, rows }));
            seq += n;
        }
        if shared.ended.load(Ordering::Acquire) && feed.is_abandoned() && feed.is_empty() {
            break;
        }
    }
}

/// Serves one WebSocket client at `rate` messages per second until the run ends, the
/// client leaves, or it stalls.
pub async fn client(mut socket: WebSocket, shared: Arc<Shared>, rate: u32) {
    let mut rx = shared.rows.subscribe();
    let hello = serde_json::json!({
        "type": "hello",
        "channels": shared.view.channels,
        "sample_hz": shared.view.sample_hz,
    });
    let timeout = shared.limits.ws_send_timeout;
    if !send(&mut socket, hello.to_string(), timeout).await {
        return;
    }
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / f64::from(rate)));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut pending: Vec<Vec<f64>> = Vec::new();
    let mut first_seq: Option<u64> = None;
    let mut next_seq: Option<u64> = None;
    let mut lost = 0u64;
    let mut closed = false;
    loop {
        tokio::select! {
            r = rx.recv(), if !closed => match r {
                Ok(b) => {
                    if let Some(expected) = next_seq {
                        lost += b.seq.saturating_sub(expected);
                    }
                    next_seq = Some(b.seq + b.rows.len() as u64);
                    first_seq.get_or_insert(b.seq);
                    pending.extend(b.rows.iter().cloned());
                    if pending.len() > MAX_PENDING_ROWS {
                        let over = pending.len() - MAX_PENDING_ROWS;
                        pending.drain(..over);
                        lost += over as u64;
                        first_seq = first_seq.map(|s| s + over as u64);
                    }
                }
                // Skipped batches show as a gap in the next one's sequence.
                Err(RecvError::Lagged(_)) => {}
                Err(RecvError::Closed) => closed = true,
            },
            _ = tick.tick() => {
                if !pending.is_empty() || lost > 0 {
                    let msg = serde_json::json!({
                        "type": "samples",
                        "seq": first_seq.unwrap_or(0),
                        "lost": lost,
                        "rows": pending,
                    });
                    if !send(&mut socket, msg.to_string(), timeout).await {
                        return;
                    }
                    pending.clear();
                    first_seq = None;
                    lost = 0;
                } else if shared.ended.load(Ordering::Acquire) {
                    let end = serde_json::json!({"type": "end"}).to_string();
                    let _ = send(&mut socket, end, timeout).await;
                    let _ = socket.send(Message::Close(None)).await;
                    return;
                }
            },
            m = socket.recv() => match m {
                // The client says nothing we act on; a close or an error ends it.
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => {}
            },
        }
    }
}

/// Sends `text`; false when the client is gone or did not take it within `timeout`.
async fn send(socket: &mut WebSocket, text: String, timeout: Duration) -> bool {
    matches!(
        tokio::time::timeout(timeout, socket.send(Message::Text(text.into()))).await,
        Ok(Ok(()))
    )
}
