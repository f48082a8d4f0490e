//! Run-time control of a running emulator: fault injection and supervision commands from the
//! operator, read from stdin or from a unix socket in the runtime directory (owner only —
//! never a network port), one command per line, one answer line per command.
//!
//! ```text
//! faults              list the scenario's faults: index, name, active or not
//! start NAME|INDEX    start a fault now
//! clear NAME|INDEX    end it now
//! rearm               re-arm after a trip (latched release)
//! trip                trip the supervision now (the safe state applies)
//! status              steps, supervisor state, trips, fault flags
//! help
//! ```
//!
//! Names are resolved here, off the loop thread; the loop receives [`LoopCommand`]s through a
//! lock-free single-producer single-consumer ring (`rtrb`, as the writer's rings: a pop is a
//! few atomics, no lock, no allocation) and applies at most [`MAX_PER_PERIOD`] of them per
//! period. The socket, its limits and how it outlives its users: [`super::control_socket`].

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use rtrb::{Consumer, Producer, RingBuffer};

use super::control_socket::{self, SocketLimits};
use super::Live;
use crate::faults::Command as FaultCommand;
use crate::supervision::SupervisorState;
use crate::{Error, Result};

/// What the loop is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopCommand {
    /// Start or end a fault.
    Fault(FaultCommand),
    /// The operator re-arms after a trip.
    Rearm,
    /// The operator trips the supervision.
    Trip,
}

/// Most commands the loop applies per period (the rest wait for the next one).
pub const MAX_PER_PERIOD: usize = 4;

/// Ring capacity, commands.
const CAPACITY: usize = 64;

/// The loop's end: pops commands, never blocks.
#[derive(Debug)]
pub struct OperatorRx {
    rx: Consumer<LoopCommand>,
}

impl OperatorRx {
    /// The next command, if one is waiting.
    pub fn pop(&mut self) -> Option<LoopCommand> {
        self.rx.pop().ok()
    }
}

/// The operator's end: resolves a command line and queues it for the loop.
pub struct OperatorTx {
    tx: Producer<LoopCommand>,
    faults: Vec<String>,
    live: Arc<Live>,
    rate_hz: f64,
}

/// A connected pair: the loop's end and the operator's. `faults` are the names of the
/// scenario's faults in order; `live` gives the status.
pub fn channel(faults: Vec<String>, live: Arc<Live>, rate_hz: f64) -> (OperatorRx, OperatorTx) {
    let (tx, rx) = RingBuffer::new(CAPACITY);
    (
        OperatorRx { rx },
        OperatorTx {
            tx,
            faults,
            live,
            rate_hz,
        },
    )
}

impl OperatorTx {
    fn fault_index(&self, arg: &str) -> std::result::Result<usize, String> {
        if let Ok(i) = arg.parse::<usize>() {
            if i < self.faults.len() {
                return Ok(i);
            }
        }
        self.faults.iter().position(|n| n == arg).ok_or_else(|| {
            if self.faults.is_empty() {
                "the scenario has no [[fault]]s".to_string()
            } else {
                format!("no fault `{arg}` (`faults` lists them)")
            }
        })
    }

    /// Queues `c` for the loop; the error says the ring is full.
    pub fn queue(&mut self, c: LoopCommand) -> std::result::Result<(), String> {
        self.tx
            .push(c)
            .map_err(|_| "the loop has not taken the last commands yet; try again".to_string())
    }

    /// Handles one command line; returns the answer line.
    pub fn handle(&mut self, line: &str) -> String {
        let line = line.trim();
        let (verb, arg) = line
            .split_once(char::is_whitespace)
            .map_or((line, ""), |(v, a)| (v, a.trim()));
        let l = &self.live;
        let r = Ordering::Relaxed;
        let answer = match verb {
            "" => Err("an empty line (help lists the commands)".into()),
            "help" => Ok(
                "commands: faults, start NAME|INDEX, clear NAME|INDEX, rearm, trip, status".into(),
            ),
            "faults" => {
                let mask = l.faults_active.load(r);
                Ok(self
                    .faults
                    .iter()
                    .enumerate()
                    .map(|(i, n)| {
                        let on = if mask & (1 << i) != 0 {
                            "active"
                        } else {
                            "idle"
                        };
                        format!("{i}: {n} ({on})")
                    })
                    .collect::<Vec<_>>()
                    .join("; "))
            }
            "start" | "clear" => self.fault_index(arg).and_then(|i| {
                let c = if verb == "start" {
                    FaultCommand::Start(i)
                } else {
                    FaultCommand::Clear(i)
                };
                self.queue(LoopCommand::Fault(c))
                    .map(|()| format!("{verb} `{}` queued", self.faults[i]))
            }),
            "rearm" => self
                .queue(LoopCommand::Rearm)
                .map(|()| "re-arm queued".into()),
            "trip" => self.queue(LoopCommand::Trip).map(|()| "trip queued".into()),
            "status" => {
                let steps = l.steps.load(r);
                Ok(format!(
                    "steps {steps} ({:.3} s), supervisor {}, trips {}, fault flags {:#04x}, \
                     faults active {:#06x}",
                    steps as f64 / self.rate_hz,
                    SupervisorState::from_code(l.supervisor.load(r))
                        .map_or("unknown", SupervisorState::name),
                    l.watchdog_trips.load(r),
                    l.fault_flags.load(r),
                    l.faults_active.load(r),
                ))
            }
            other => Err(format!("unknown command `{other}` (help lists them)")),
        };
        match answer {
            Ok(a) => format!("ok: {a}"),
            Err(e) => format!("error: {e}"),
        }
    }
}

/// Where the operator's commands come from.
pub enum OperatorSource {
    /// A stream of lines, one command per line, each answer written to `answers` (the binary
    /// passes its stdin and stdout).
    Lines {
        /// The commands.
        commands: Box<dyn BufRead + Send>,
        /// Where each answer goes, one line each.
        answers: Box<dyn Write + Send>,
    },
    /// A unix stream socket at this path (created with mode 0600 in a 0700 directory),
    /// within the default [`SocketLimits`].
    Socket(PathBuf),
}

/// The runtime directory of amb-hil's sockets and token files: `$XDG_RUNTIME_DIR/amb-hil`,
/// or `/tmp/amb-hil-<uid>` when there is none.
pub fn runtime_dir() -> PathBuf {
    std::env::var_os("XDG_RUNTIME_DIR")
        .map(|d| PathBuf::from(d).join("amb-hil"))
        .unwrap_or_else(|| {
            // SAFETY: getuid has no preconditions.
            let uid = unsafe { libc::getuid() };
            PathBuf::from(format!("/tmp/amb-hil-{uid}"))
        })
}

/// The default socket path: `<runtime_dir>/<rig>.sock`.
pub fn default_socket(rig: &str) -> PathBuf {
    runtime_dir().join(format!("{rig}.sock"))
}

/// The control threads: serve `source` until `stop` is set, then remove its socket.
pub struct OperatorServer {
    handle: JoinHandle<()>,
    stop: Arc<AtomicBool>,
    path: Option<PathBuf>,
}

impl OperatorServer {
    /// Starts serving commands from `source` into `tx`.
    pub fn start(source: OperatorSource, mut tx: OperatorTx) -> Result<OperatorServer> {
        let stop = Arc::new(AtomicBool::new(false));
        let stop_t = stop.clone();
        let (handle, path) = match source {
            OperatorSource::Lines {
                commands,
                mut answers,
            } => {
                let h = std::thread::Builder::new()
                    .name("amb-hil-control".into())
                    .spawn(move || {
                        for line in commands.lines() {
                            let Ok(line) = line else { break };
                            if stop_t.load(Ordering::Relaxed) {
                                break;
                            }
                            let a = tx.handle(&line);
                            let written = answers
                                .write_all(a.as_bytes())
                                .and_then(|()| answers.write_all(b"\n"))
                                .and_then(|()| answers.flush());
                            if let Err(e) = written {
                                tracing::warn!("operator answers: {e}; no more answers");
                                break;
                            }
                        }
                    })
                    .map_err(|e| Error::Run(format!("cannot start the control thread: {e}")))?;
                (h, None)
            }
            OperatorSource::Socket(path) => {
                let shown = path.display().to_string();
                let server = OperatorServer::socket(path, tx, SocketLimits::default())?;
                tracing::info!("control socket: {shown}");
                return Ok(server);
            }
        };
        Ok(OperatorServer { handle, stop, path })
    }

    /// Starts serving commands from a socket at `path` into `tx`, within `limits`.
    pub fn socket(path: PathBuf, tx: OperatorTx, limits: SocketLimits) -> Result<OperatorServer> {
        let stop = Arc::new(AtomicBool::new(false));
        let handle = control_socket::start(&path, tx, limits, stop.clone())?;
        Ok(OperatorServer {
            handle,
            stop,
            path: Some(path),
        })
    }

    /// The socket's path, if it serves one.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// Stops serving (a stdin reader ends at its next line or EOF); a socket's thread ends
    /// after its clients and removes its socket file.
    pub fn finish(self) {
        self.stop.store(true, Ordering::Relaxed);
        if self.path.is_some() {
            let _ = self.handle.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::control_socket::{MAX_CLIENTS, MAX_LINE_BYTES};
    use std::io::{BufReader, Read};
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::net::UnixStream;
    use std::time::Duration;

    fn tx(faults: &[&str]) -> (OperatorRx, OperatorTx) {
        channel(
            faults.iter().map(|s| s.to_string()).collect(),
            Arc::new(Live::default()),
            5000.0,
        )
    }

    #[test]
    fn commands_resolve_names_and_indices_off_the_loop() {
        let (mut rx, mut tx) = tx(&["stuck", "loss"]);
        assert_eq!(tx.handle("start loss"), "ok: start `loss` queued");
        assert_eq!(tx.handle("clear 0"), "ok: clear `stuck` queued");
        assert_eq!(tx.handle("rearm"), "ok: re-arm queued");
        assert_eq!(tx.handle("  trip  "), "ok: trip queued");
        assert_eq!(rx.pop(), Some(LoopCommand::Fault(FaultCommand::Start(1))));
        assert_eq!(rx.pop(), Some(LoopCommand::Fault(FaultCommand::Clear(0))));
        assert_eq!(rx.pop(), Some(LoopCommand::Rearm));
        assert_eq!(rx.pop(), Some(LoopCommand::Trip));
        assert_eq!(rx.pop(), None);
        assert!(tx
            .handle("start nope")
            .starts_with("error: no fault `nope`"));
        assert!(tx.handle("start 7").starts_with("error:"));
        assert!(tx.handle("explode").starts_with("error: unknown command"));
        assert!(tx.handle(" \r").starts_with("error: an empty line"));
        assert_eq!(tx.handle("faults"), "ok: 0: stuck (idle); 1: loss (idle)");
        assert!(tx.handle("status").starts_with("ok: steps 0"));
    }

    #[test]
    fn a_full_ring_is_said_not_blocked_on() {
        let (_rx, mut tx) = tx(&[]);
        for _ in 0..CAPACITY {
            assert!(tx.handle("rearm").starts_with("ok"));
        }
        assert!(tx
            .handle("rearm")
            .starts_with("error: the loop has not taken"));
        assert!(tx.handle("start x").contains("no [[fault]]s"));
    }

    /// Failure guard of every read of these tests (none waits for it when all is well).
    const GUARD: Duration = Duration::from_secs(10);

    /// A socket served within `limits` in a fresh directory `name`.
    fn serve(name: &str, limits: SocketLimits) -> (PathBuf, OperatorServer, OperatorRx) {
        let dir = std::env::temp_dir().join(format!("amb-hil-ctl-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (rx, tx) = tx(&["stuck"]);
        let server = OperatorServer::socket(dir.join("rig.sock"), tx, limits).unwrap();
        (dir.join("rig.sock"), server, rx)
    }

    fn connect(path: &Path) -> UnixStream {
        let s = UnixStream::connect(path).unwrap();
        s.set_read_timeout(Some(GUARD)).unwrap();
        s
    }

    /// The next answer line (empty at the end of the stream).
    fn answer(s: &UnixStream) -> String {
        let mut line = String::new();
        BufReader::new(s).read_line(&mut line).unwrap();
        line.trim_end().to_string()
    }

    fn ask(s: &mut UnixStream, line: &[u8]) -> String {
        s.write_all(line).unwrap();
        answer(s)
    }

    /// Whether the server closed `s` (an end of stream, or a reset: it closed with bytes of
    /// ours unread).
    fn closed(mut s: &UnixStream) -> bool {
        match s.read(&mut [0u8; 64]) {
            Ok(n) => n == 0,
            Err(e) => e.kind() == std::io::ErrorKind::ConnectionReset,
        }
    }

    fn finish(path: &Path, server: OperatorServer) {
        server.finish();
        assert!(!path.exists(), "socket removed at the end");
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }

    /// 64 idle connections used to leave `status` unanswered: with all but one of the
    /// clients' places held by idle ones, the last place still answers at once.
    #[test]
    fn idle_clients_do_not_hold_up_a_status() {
        let (path, server, _rx) = serve("idle-many", SocketLimits::default());
        let idle: Vec<UnixStream> = (1..MAX_CLIENTS).map(|_| connect(&path)).collect();
        let mut s = connect(&path);
        assert!(ask(&mut s, b"status\n").starts_with("ok: steps 0"));
        drop((idle, s));
        finish(&path, server);
    }

    /// One client more than the limit is answered `busy` and closed; a place that frees is
    /// served again.
    #[test]
    fn a_client_over_the_limit_is_told_busy() {
        let (path, server, _rx) = serve("busy", SocketLimits::default());
        let mut held: Vec<UnixStream> = (0..MAX_CLIENTS).map(|_| connect(&path)).collect();
        let over = connect(&path);
        assert_eq!(
            answer(&over),
            format!("error: busy: {MAX_CLIENTS} clients at most")
        );
        assert!(closed(&over));
        assert!(ask(&mut held[0], b"status\n").starts_with("ok: steps"));
        drop(held.pop());
        let t0 = std::time::Instant::now();
        loop {
            let mut s = connect(&path);
            let a = ask(&mut s, b"status\n");
            if a.starts_with("ok: steps") {
                break;
            }
            assert!(a.starts_with("error: busy"), "{a}");
            assert!(t0.elapsed() < GUARD, "the freed place is never served");
            std::thread::sleep(Duration::from_millis(20));
        }
        drop(held);
        finish(&path, server);
    }

    /// A 4 MiB line without a newline used to close the socket for the rest of the run: it
    /// is answered with an error after 4 KiB, its connection closed, and the next client is
    /// served.
    #[test]
    fn a_line_over_4_kib_is_refused_and_the_socket_serves_on() {
        let (path, server, _rx) = serve("long", SocketLimits::default());
        let s = connect(&path);
        let mut w = s.try_clone().unwrap();
        // The server stops reading after 4 KiB: the rest of the write fails, as it should.
        let writer = std::thread::spawn(move || w.write_all(&vec![b'a'; 4 << 20]).is_err());
        assert_eq!(answer(&s), "error: a line longer than 4096 bytes; closing");
        assert!(closed(&s));
        drop(s);
        assert!(writer.join().unwrap(), "the server closed its end");
        let mut whole = format!("start {}\n", "x".repeat(MAX_LINE_BYTES - 6)).into_bytes();
        let mut next = connect(&path);
        assert!(
            ask(&mut next, &whole).starts_with("error: no fault"),
            "4096 bytes is a line"
        );
        whole.insert(0, b' ');
        assert!(ask(&mut next, &whole).starts_with("error: a line longer than 4096"));
        finish(&path, server);
    }

    /// Bytes that are not UTF-8, an empty line and an unknown command each get an error line;
    /// the connection stays open.
    #[test]
    fn junk_gets_an_error_line_each() {
        let (path, server, mut rx) = serve("junk", SocketLimits::default());
        let mut s = connect(&path);
        assert!(ask(&mut s, b"\xff\xfe status\n").starts_with("error: not UTF-8"));
        assert!(ask(&mut s, b"\n").starts_with("error: an empty line"));
        assert!(ask(&mut s, b"\r\n").starts_with("error: an empty line"));
        assert!(ask(&mut s, b"explode now\n").starts_with("error: unknown command `explode`"));
        assert_eq!(ask(&mut s, b"start stuck\r\n"), "ok: start `stuck` queued");
        assert_eq!(rx.pop(), Some(LoopCommand::Fault(FaultCommand::Start(0))));
        finish(&path, server);
    }

    /// A client that sends no command within the idle timeout is told so and closed; one
    /// that sends them in time is not.
    #[test]
    fn an_idle_client_is_closed_after_the_timeout() {
        let limits = SocketLimits {
            idle_timeout: Duration::from_millis(300),
            ..SocketLimits::default()
        };
        let (path, server, _rx) = serve("idle", limits);
        let idle = connect(&path);
        let mut busy = connect(&path);
        for _ in 0..5 {
            assert!(ask(&mut busy, b"status\n").starts_with("ok"));
            std::thread::sleep(Duration::from_millis(100));
        }
        assert_eq!(answer(&idle), "error: no command for 0.3 s; closing");
        assert!(closed(&idle));
        finish(&path, server);
    }

    /// The socket file removed (a tmp cleaner, a careless `rm`) left the listener unreachable
    /// for the rest of the run: it is created again at the same path, owner only.
    #[test]
    fn a_removed_socket_file_is_created_again() {
        let (path, server, _rx) = serve("removed", SocketLimits::default());
        std::fs::remove_file(&path).unwrap();
        let t0 = std::time::Instant::now();
        while !path.exists() {
            assert!(t0.elapsed() < GUARD, "the socket is not created again");
            std::thread::sleep(Duration::from_millis(20));
        }
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        assert!(ask(&mut connect(&path), b"status\n").starts_with("ok: steps"));
        finish(&path, server);
    }

    #[test]
    fn the_socket_is_private_and_answers_each_line() {
        let dir = std::env::temp_dir().join(format!("amb-hil-ctl-{}", std::process::id()));
        let path = dir.join("rig.sock");
        let (mut rx, tx) = tx(&["stuck"]);
        let server = OperatorServer::start(OperatorSource::Socket(path.clone()), tx).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        let dmode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(dmode, 0o700);
        let mut s = UnixStream::connect(&path).unwrap();
        s.write_all(b"start stuck\nbogus\n").unwrap();
        let mut r = BufReader::new(s.try_clone().unwrap());
        let mut a = String::new();
        r.read_line(&mut a).unwrap();
        assert_eq!(a.trim(), "ok: start `stuck` queued");
        a.clear();
        r.read_line(&mut a).unwrap();
        assert!(a.starts_with("error: unknown command"), "{a}");
        assert_eq!(rx.pop(), Some(LoopCommand::Fault(FaultCommand::Start(0))));
        drop(s);
        server.finish();
        assert!(!path.exists(), "socket removed at the end");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
