//! The live panel and its HTTP/WebSocket API (`docs/api.md`): one more host of a session,
//! never a part of the loop.
//!
//! The server runs on its own thread (`amb-hil-http`) with a tokio current-thread runtime:
//! axum routes on hyper connections that the accept loop here starts itself, so the header
//! read timeout and the connection cap apply from the first byte. It reads what the loop
//! publishes — [`Live`]'s relaxed atomics, and decimated telemetry rows that the loop pushes
//! into a lock-free single-producer ring (`rtrb`, as the writer's: a push is a few atomics
//! and a copy, no lock, no allocation, no system call; a full ring drops the row and counts
//! it) — and queues commands through the operator's ring. A slow client loses rows and is
//! told how many; nothing it does reaches back to the loop.
//!
//! Security (a bench emulator that can inject faults): loopback by default, a non-loopback
//! address only when asked; the `Host` and `Origin` checks of [`guard`]; a random bearer token
//! per run for every command, in a 0600 file of the runtime directory, never logged; bodies,
//! headers, connections and WebSocket clients bounded ([`Limits`]).

mod api;
mod guard;
mod metrics;
mod stream;

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::Duration;

use rtrb::Consumer;

use crate::runtime::operator::OperatorTx;
use crate::runtime::writer::TelemetryRow;
use crate::runtime::Live;
use crate::{Error, Result};

pub use guard::Hosts;

/// The default listening address.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8686";

/// Rows per second the loop publishes to the panel (decimated from the loop rate): enough
/// for an orbit of 40 points per revolution at 25 Hz, and few enough that a JSON stream of
/// every channel stays small.
pub const SAMPLE_HZ: f64 = 1000.0;

/// Rows the loop's ring to the panel holds: 4 s at [`SAMPLE_HZ`], far more than the server
/// needs between two polls (every [`stream::POLL`]).
pub const RING_ROWS: usize = 4096;

/// The bounds of the server.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Largest request body, bytes.
    pub body_bytes: usize,
    /// Time for a client to send its request headers.
    pub header_timeout: Duration,
    /// Time for a request (not a WebSocket) to be answered.
    pub request_timeout: Duration,
    /// Connections at once; more are closed at once.
    pub connections: usize,
    /// WebSocket clients at once; more get 503.
    pub ws_clients: usize,
    /// Largest message a WebSocket client may send, bytes.
    pub ws_message_bytes: usize,
    /// Time a WebSocket send may take before the client is dropped as stalled.
    pub ws_send_timeout: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            body_bytes: 4096,
            header_timeout: Duration::from_secs(5),
            request_timeout: Duration::from_secs(10),
            connections: 64,
            ws_clients: 8,
            ws_message_bytes: 4096,
            ws_send_timeout: Duration::from_secs(2),
        }
    }
}

/// How to serve the panel.
#[derive(Clone)]
pub struct PanelConfig {
    /// Listening address (port 0: any free port).
    pub addr: SocketAddr,
    /// Folder of the token file (None: the service's `$RUNTIME_DIRECTORY` under systemd, else
    /// the runtime directory, `$XDG_RUNTIME_DIR/amb-hil`, else `/tmp/amb-hil-<uid>`).
    pub token_dir: Option<PathBuf>,
    /// After the run ends, serve this long (the end of the streams, `/api/summary`).
    pub linger: Duration,
    /// The bounds.
    pub limits: Limits,
    /// The command token (random per invocation; never logged).
    pub token: String,
}

impl std::fmt::Debug for PanelConfig {
    /// Everything but the token.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PanelConfig")
            .field("addr", &self.addr)
            .field("token_dir", &self.token_dir)
            .field("linger", &self.linger)
            .field("limits", &self.limits)
            .finish_non_exhaustive()
    }
}

impl PanelConfig {
    /// `--http ADDR` and `--http-allow-remote`: a loopback address, or any with
    /// `allow_remote`.
    pub fn parse(addr: &str, allow_remote: bool) -> Result<PanelConfig> {
        let addr: SocketAddr = addr.parse().map_err(|_| {
            Error::Usage(format!(
                "--http {addr}: not an address with a port (for example {DEFAULT_ADDR})"
            ))
        })?;
        if !addr.ip().is_loopback() && !allow_remote {
            return Err(Error::Usage(format!(
                "--http {addr}: not a loopback address; the panel can inject faults, so it \
                 listens on the bench's network only with --http-allow-remote (better: keep \
                 {DEFAULT_ADDR} and use an SSH tunnel, ssh -L 8686:127.0.0.1:8686 <bench>)"
            )));
        }
        Ok(PanelConfig {
            addr,
            token_dir: None,
            linger: Duration::from_secs(2),
            limits: Limits::default(),
            token: random_token()?,
        })
    }
}

/// What the panel shows of the rig, fixed for the run (`GET /api/rig`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct RigView {
    /// Rig name.
    pub rig: String,
    /// Scenario name.
    pub scenario: String,
    /// Interface version, `major.minor`.
    pub interface: String,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Rows per second of the stream, Hz.
    pub sample_hz: f64,
    /// C_min, the smallest touchdown clearance, m.
    pub clearance_m: Option<f64>,
    /// ISO 14839-2 zone boundaries, m.
    pub zone_limits_m: std::collections::BTreeMap<String, f64>,
    /// Sensor stations.
    pub sensors: Vec<String>,
    /// AMB bearings.
    pub bearings: Vec<String>,
    /// Touchdown bearings.
    pub touchdowns: Vec<TouchdownView>,
    /// Every channel of the stream, in row order.
    pub channels: Vec<Channel>,
    /// The scenario's faults, in order.
    pub faults: Vec<String>,
    /// The supervision's limits.
    pub supervision: SupervisionView,
    /// The bus's bit rates (the wire time behind `/api/status`'s bus load).
    pub bitrates: BitratesView,
}

/// The bus's bit rates, bit/s.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct BitratesView {
    /// Nominal (arbitration) bit rate.
    pub nominal: f64,
    /// CAN FD data-phase bit rate (the nominal one where there is no bit-rate switch).
    pub data: f64,
}

/// The supervision's limits, for reading its live figures against.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SupervisionView {
    /// The command watchdog's timeout, s.
    pub watchdog_s: f64,
    /// The heartbeat's timeout, s (None: not monitored).
    pub heartbeat_timeout_s: Option<f64>,
    /// Periods in E2E's window.
    pub window: u32,
    /// The link is invalid with more bad periods than this in the window.
    pub window_max_errors: u32,
}

/// A touchdown bearing on the panel.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TouchdownView {
    /// Its station.
    pub station: String,
    /// Its radial clearance, m.
    pub clearance_m: f64,
}

/// A telemetry channel: name and unit.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Channel {
    /// Column name.
    pub name: String,
    /// SI unit.
    pub unit: String,
}

/// The channels of a telemetry header (`name [unit],…`).
pub fn channels_of(header: &str) -> Vec<Channel> {
    header
        .trim_end()
        .split(',')
        .map(|c| match c.split_once(" [") {
            Some((name, unit)) => Channel {
                name: name.to_string(),
                unit: unit.trim_end_matches(']').to_string(),
            },
            None => Channel {
                name: c.to_string(),
                unit: String::new(),
            },
        })
        .collect()
}

/// What the handlers share.
pub(crate) struct Shared {
    live: Arc<Live>,
    view: RigView,
    /// The rig view as JSON, made once.
    view_json: String,
    commands: Option<Mutex<OperatorTx>>,
    token: String,
    hosts: Hosts,
    limits: Limits,
    ws_clients: AtomicUsize,
    rows: tokio::sync::broadcast::Sender<Arc<stream::Batch>>,
    ended: AtomicBool,
    end: tokio::sync::Notify,
    summary: OnceLock<String>,
    metrics: metrics::Metrics,
}

/// A running panel server.
pub struct PanelServer {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    shutdown: Arc<tokio::sync::Notify>,
    addr: SocketAddr,
    token_file: PathBuf,
    linger: Duration,
}

impl PanelServer {
    /// Binds `config.addr`, writes the token file and starts the server thread. `feed`: the
    /// loop's ring of decimated rows; `commands`: the operator's end of the loop's command
    /// ring (None: the panel only watches, and every command is refused).
    pub fn start(
        config: &PanelConfig,
        view: RigView,
        live: Arc<Live>,
        commands: Option<OperatorTx>,
        feed: Consumer<TelemetryRow>,
    ) -> Result<PanelServer> {
        let listener = TcpListener::bind(config.addr)
            .map_err(|e| Error::Run(format!("--http {}: cannot listen: {e}", config.addr)))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| Error::Run(format!("--http {}: {e}", config.addr)))?;
        let addr = listener
            .local_addr()
            .map_err(|e| Error::Run(format!("--http {}: {e}", config.addr)))?;
        let token = config.token.clone();
        let dir = config.token_dir.clone().unwrap_or_else(|| {
            std::env::var_os("RUNTIME_DIRECTORY")
                .map(PathBuf::from)
                .unwrap_or_else(crate::runtime::operator::runtime_dir)
        });
        let token_file = dir.join(format!("{}.http-token", view.rig));
        write_private(&token_file, &token)?;
        let (rows, _) = tokio::sync::broadcast::channel(stream::BATCHES);
        let view_json = serde_json::to_string(&view).map_err(|e| Error::Run(e.to_string()))?;
        let shared = Arc::new(Shared {
            metrics: metrics::Metrics::new(live.clone()),
            live,
            view,
            view_json,
            commands: commands.map(Mutex::new),
            token,
            hosts: Hosts::of(addr),
            limits: config.limits,
            ws_clients: AtomicUsize::new(0),
            rows,
            ended: AtomicBool::new(false),
            end: tokio::sync::Notify::new(),
            summary: OnceLock::new(),
        });
        let shutdown = Arc::new(tokio::sync::Notify::new());
        let (s, stop) = (shared.clone(), shutdown.clone());
        let thread = std::thread::Builder::new()
            .name("amb-hil-http".into())
            .spawn(move || api::serve(listener, s, feed, stop))
            .map_err(|e| Error::Run(format!("cannot start the panel's thread: {e}")))?;
        tracing::info!(
            "panel: http://{addr}/ (the command token is in {}, mode 0600)",
            token_file.display()
        );
        Ok(PanelServer {
            shared,
            thread: Some(thread),
            shutdown,
            addr,
            token_file,
            linger: config.linger,
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The panel's URL with the command token in its fragment (for the user's terminal only:
    /// never log it).
    pub fn url(&self) -> String {
        format!("http://{}/#token={}", self.addr, self.shared.token)
    }

    /// The command token (for tests and the token file).
    pub fn token(&self) -> &str {
        &self.shared.token
    }

    /// The file that holds the token (mode 0600).
    pub fn token_file(&self) -> &Path {
        &self.token_file
    }

    /// The run has ended with `summary` (its `summary.json`, None after an error): the
    /// streams say so and close, `/api/summary` answers; then, after the linger time, the
    /// server stops and the token file goes.
    pub fn finish(mut self, summary: Option<String>) {
        if let Some(s) = summary {
            let _ = self.shared.summary.set(s);
        }
        self.shared.ended.store(true, Ordering::Release);
        self.shared.end.notify_waiters();
        std::thread::sleep(self.linger);
        self.stop();
    }

    fn stop(&mut self) {
        self.shutdown.notify_one();
        if let Some(t) = self.thread.take() {
            if t.join().is_err() {
                tracing::error!("the panel's thread panicked");
            }
        }
        let _ = std::fs::remove_file(&self.token_file);
    }
}

impl Drop for PanelServer {
    fn drop(&mut self) {
        // An early return of the session still stops the server and removes the token.
        self.stop();
    }
}

/// 32 random bytes from the kernel, as hex.
fn random_token() -> Result<String> {
    use std::io::Read;
    let mut b = [0u8; 32];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .map_err(|e| Error::Run(format!("cannot draw the panel's token: {e}")))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// Writes `text` to `path`, created with mode 0600 in a folder of mode 0700.
fn write_private(path: &Path, text: &str) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
    if let Some(dir) = path.parent() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)
            .map_err(|e| Error::io(dir, e))?;
    }
    let _ = std::fs::remove_file(path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| Error::io(path, e))
}
