//! The routes of `docs/api.md`, and the accept loop that serves them.

use std::net::TcpListener;
use std::sync::atomic::Ordering::{self, Relaxed};
use std::sync::Arc;

use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{DefaultBodyLimit, Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use rtrb::Consumer;
use tokio::sync::Notify;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::timeout::TimeoutLayer;

use super::guard::{self, refuse};
use super::{stream, Shared};
use crate::runtime::operator::LoopCommand;
use crate::runtime::writer::TelemetryRow;
use crate::supervision::e2e::LinkState;
use crate::supervision::{StatusCounts, SupervisorState, TripCause};

/// The panel page (one file, no external requests).
const INDEX_HTML: &str = include_str!("index.html");

/// Runs the server on this thread until `shutdown`; the pump of the stream beside it.
pub(super) fn serve(
    listener: TcpListener,
    shared: Arc<Shared>,
    feed: Consumer<TelemetryRow>,
    shutdown: Arc<Notify>,
) {
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            tracing::error!("panel: cannot start its runtime: {e}; no panel for this run");
            return;
        }
    };
    rt.block_on(async move {
        let listener = match tokio::net::TcpListener::from_std(listener) {
            Ok(l) => l,
            Err(e) => {
                tracing::error!("panel: {e}; no panel for this run");
                return;
            }
        };
        tokio::spawn(stream::pump(shared.clone(), feed));
        let app = router(shared.clone());
        let slots = Arc::new(tokio::sync::Semaphore::new(shared.limits.connections));
        loop {
            let (tcp, _) = tokio::select! {
                _ = shutdown.notified() => break,
                a = listener.accept() => match a {
                    Ok(a) => a,
                    Err(e) => {
                        // Out of descriptors and the like: say it, wait, go on listening.
                        tracing::warn!("panel: accept: {e}");
                        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
                        continue;
                    }
                },
            };
            // Beyond the connection cap the newest is closed at once.
            let Ok(slot) = slots.clone().try_acquire_owned() else {
                drop(tcp);
                continue;
            };
            let svc = TowerToHyperService::new(app.clone());
            let header_timeout = shared.limits.header_timeout;
            tokio::spawn(async move {
                let conn = hyper::server::conn::http1::Builder::new()
                    .timer(TokioTimer::new())
                    .header_read_timeout(header_timeout)
                    .serve_connection(TokioIo::new(tcp), svc)
                    .with_upgrades();
                // A client's broken connection ends its task, nothing else.
                let _ = conn.await;
                drop(slot);
            });
        }
    });
}

fn router(shared: Arc<Shared>) -> Router {
    let limits = shared.limits;
    let api = Router::new()
        .route("/", get(|| async { Html(INDEX_HTML) }))
        .route("/api/status", get(status))
        .route("/api/rig", get(rig))
        .route("/api/faults", get(faults))
        .route("/api/faults/{name}/{action}", post(fault_command))
        .route("/api/rearm", post(rearm))
        .route("/api/trip", post(trip))
        .route("/api/summary", get(summary))
        .route("/metrics", get(metrics))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            limits.request_timeout,
        ));
    Router::new()
        .route("/api/stream", get(stream_upgrade))
        .merge(api)
        .fallback(|| async { refuse(StatusCode::NOT_FOUND, "no such path (docs/api.md)") })
        .layer(axum::middleware::from_fn_with_state(
            shared.clone(),
            guard::check,
        ))
        .layer(RequestBodyLimitLayer::new(limits.body_bytes))
        .layer(DefaultBodyLimit::max(limits.body_bytes))
        .with_state(shared)
}

fn json(status: StatusCode, body: String) -> Response {
    (status, [(header::CONTENT_TYPE, "application/json")], body).into_response()
}

async fn status(State(s): State<Arc<Shared>>) -> Response {
    json(StatusCode::OK, status_json(&s).to_string())
}

/// `GET /api/status` (docs/api.md).
pub(super) fn status_json(s: &Shared) -> serde_json::Value {
    let l = &s.live;
    let rate = s.view.rate_hz;
    let step = l.steps.load(Relaxed);
    let at = |step: u64, count: u64| (count > 0).then(|| step as f64 / rate);
    let trips = l.watchdog_trips.load(Ordering::Acquire);
    let releases = l.releases.load(Ordering::Acquire);
    let us = |h: &crate::runtime::histogram::Histogram| {
        serde_json::json!({
            "p50": h.quantile_ns(0.5) as f64 / 1e3,
            "p99": h.quantile_ns(0.99) as f64 / 1e3,
            "max": h.max_ns() as f64 / 1e3,
        })
    };
    let e2e: serde_json::Map<String, serde_json::Value> = StatusCounts::NAMES
        .iter()
        .zip(&l.e2e)
        .map(|(n, c)| (n.to_string(), c.load(Relaxed).into()))
        .collect();
    let wire_s = l.wire_ns.load(Relaxed) as f64 / 1e9;
    let mask = l.faults_active.load(Relaxed);
    let active: Vec<&str> = s
        .view
        .faults
        .iter()
        .enumerate()
        .filter(|(i, _)| *i < 32 && mask & (1 << i) != 0)
        .map(|(_, n)| n.as_str())
        .collect();
    serde_json::json!({
        "running": !s.ended.load(Ordering::Acquire),
        "step": step,
        "time_s": step as f64 / rate,
        "rate_hz": rate,
        "speed_hz": f64::from_bits(l.speed_hz_bits.load(Relaxed)),
        "speed_command_hz": f64::from_bits(l.speed_command_hz_bits.load(Relaxed)),
        "supervisor": {
            "state": SupervisorState::from_code(l.supervisor.load(Relaxed)).map_or("unknown", SupervisorState::name),
            "trip_cause": TripCause::from_code(l.trip_cause.load(Relaxed)).map_or("unknown", TripCause::name),
            "trips": trips,
            "releases": releases,
            "last_trip_s": at(l.trip_step.load(Relaxed), trips),
            "last_release_s": at(l.release_step.load(Relaxed), releases),
            "rearm_requests": l.rearm_requests.load(Relaxed),
            "link": {
                "state": LinkState::from_code(l.link.load(Relaxed)).map_or("unknown", LinkState::name),
                "ok": l.window_ok.load(Relaxed),
                "errors": l.window_errors.load(Relaxed),
            },
            "heartbeat_age_s": match l.heartbeat_age_steps.load(Relaxed) {
                u64::MAX => None,
                n => Some(n as f64 / rate),
            },
            "controller_rate_hz": match f64::from_bits(l.controller_rate_said_bits.load(Relaxed)) {
                r if r > 0.0 => Some(r),
                _ => None,
            },
        },
        "e2e": e2e,
        "loop": {
            "overruns": l.overruns.load(Relaxed),
            "latency_us": us(&l.latency),
            "compute_us": us(&l.compute),
            "loop_delay_us": us(&l.loop_delay),
        },
        "bus": {
            "wire_s": wire_s,
            "load": if step > 0 { wire_s / (step as f64 / rate) } else { 0.0 },
        },
        "frames": {
            "in": l.frames_in.load(Relaxed),
            "out": l.frames_out.load(Relaxed),
            "bad": l.bad_frames.load(Relaxed),
            "kernel_drops": l.kernel_drops.load(Relaxed),
            "bus_off": l.bus_off.load(Relaxed),
        },
        "contacts": l.contacts.load(Relaxed),
        "fault_flags": l.fault_flags.load(Relaxed),
        "faults_active": active,
        "telemetry_dropped": l.telemetry_dropped.load(Relaxed),
        "stream": {
            "published": l.stream_published.load(Relaxed),
            "dropped": l.stream_dropped.load(Relaxed),
        },
    })
}

async fn rig(State(s): State<Arc<Shared>>) -> Response {
    json(StatusCode::OK, s.view_json.clone())
}

async fn faults(State(s): State<Arc<Shared>>) -> Response {
    let mask = s.live.faults_active.load(Relaxed);
    let list: Vec<serde_json::Value> = s
        .view
        .faults
        .iter()
        .enumerate()
        .map(|(i, n)| serde_json::json!({"index": i, "name": n, "active": i < 32 && mask & (1 << i) != 0}))
        .collect();
    json(StatusCode::OK, serde_json::Value::from(list).to_string())
}

/// Queues `c` for the loop.
fn command(s: &Shared, c: LoopCommand, said: String) -> Response {
    let Some(tx) = &s.commands else {
        return refuse(StatusCode::CONFLICT, "this run takes no commands");
    };
    if s.ended.load(Ordering::Acquire) {
        return refuse(StatusCode::CONFLICT, "the run has ended");
    }
    let queued = match tx.lock() {
        Ok(mut tx) => tx.queue(c),
        Err(_) => Err("the command queue is broken".to_string()),
    };
    match queued {
        Ok(()) => json(
            StatusCode::ACCEPTED,
            serde_json::json!({ "ok": said }).to_string(),
        ),
        Err(e) => refuse(StatusCode::SERVICE_UNAVAILABLE, e),
    }
}

/// A command takes no body: anything there (JSON or not) is refused.
fn no_body(body: &axum::body::Bytes) -> Option<Response> {
    (!body.is_empty()).then(|| refuse(StatusCode::BAD_REQUEST, "commands take no body"))
}

async fn fault_command(
    State(s): State<Arc<Shared>>,
    Path((name, action)): Path<(String, String)>,
    body: axum::body::Bytes,
) -> Response {
    if let Some(r) = no_body(&body) {
        return r;
    }
    let found = name
        .parse::<usize>()
        .ok()
        .filter(|i| *i < s.view.faults.len())
        .or_else(|| s.view.faults.iter().position(|n| *n == name));
    let Some(i) = found else {
        return refuse(
            StatusCode::NOT_FOUND,
            format!("no fault `{name}` (GET /api/faults lists them)"),
        );
    };
    let c = match action.as_str() {
        "start" => crate::faults::Command::Start(i),
        "clear" => crate::faults::Command::Clear(i),
        other => {
            return refuse(
                StatusCode::NOT_FOUND,
                format!("`{other}`: a fault takes start or clear"),
            )
        }
    };
    let said = format!("{action} `{}` queued", s.view.faults[i]);
    command(&s, LoopCommand::Fault(c), said)
}

async fn rearm(State(s): State<Arc<Shared>>, body: axum::body::Bytes) -> Response {
    no_body(&body).unwrap_or_else(|| command(&s, LoopCommand::Rearm, "re-arm queued".into()))
}

async fn trip(State(s): State<Arc<Shared>>, body: axum::body::Bytes) -> Response {
    no_body(&body).unwrap_or_else(|| command(&s, LoopCommand::Trip, "trip queued".into()))
}

async fn summary(State(s): State<Arc<Shared>>) -> Response {
    match s.summary.get() {
        Some(text) => json(StatusCode::OK, text.clone()),
        None => refuse(StatusCode::CONFLICT, "the run has not ended"),
    }
}

async fn metrics(State(s): State<Arc<Shared>>) -> Response {
    (
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        s.metrics.text(),
    )
        .into_response()
}

#[derive(serde::Deserialize)]
struct StreamQuery {
    rate: Option<String>,
}

/// Takes a WebSocket client slot; gives it back when dropped.
struct ClientSlot(Arc<Shared>);

impl Drop for ClientSlot {
    fn drop(&mut self) {
        self.0.ws_clients.fetch_sub(1, Relaxed);
    }
}

async fn stream_upgrade(
    State(s): State<Arc<Shared>>,
    Query(q): Query<StreamQuery>,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Response {
    let rate = match q.rate.as_deref().map(str::parse::<u32>) {
        None => 30,
        Some(Ok(r)) if (1..=stream::MAX_RATE).contains(&r) => r,
        Some(_) => {
            return refuse(
                StatusCode::BAD_REQUEST,
                format!("rate: messages per second, 1 … {}", stream::MAX_RATE),
            )
        }
    };
    let ws = match ws {
        Ok(ws) => ws,
        Err(e) => return refuse(StatusCode::BAD_REQUEST, format!("a WebSocket upgrade: {e}")),
    };
    let n = s.ws_clients.fetch_add(1, Relaxed);
    let slot = ClientSlot(s.clone());
    if n >= s.limits.ws_clients {
        drop(slot);
        return refuse(
            StatusCode::SERVICE_UNAVAILABLE,
            format!("{} stream clients already", s.limits.ws_clients),
        );
    }
    ws.max_message_size(s.limits.ws_message_bytes)
        .max_frame_size(s.limits.ws_message_bytes)
        .on_upgrade(move |socket| async move {
            stream::client(socket, slot.0.clone(), rate).await;
            drop(slot);
        })
}
