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
//! period.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use rtrb::{Consumer, Producer, RingBuffer};

use super::Live;
use crate::faults::Command as FaultCommand;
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

    fn queue(&mut self, c: LoopCommand) -> std::result::Result<(), String> {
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
            "" => return String::new(),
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
                    match l.supervisor.load(r) {
                        0 => "waiting",
                        1 => "armed",
                        2 => "tripped",
                        _ => "rearming",
                    },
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
    /// A unix stream socket at this path (created with mode 0600 in a 0700 directory).
    Socket(PathBuf),
}

/// The default socket path: `$XDG_RUNTIME_DIR/amb-hil/<rig>.sock` (or `/tmp/amb-hil-<uid>/`
/// when there is no runtime directory).
pub fn default_socket(rig: &str) -> PathBuf {
    let dir = std::env::var_os("XDG_RUNTIME_DIR")
        .map(|d| PathBuf::from(d).join("amb-hil"))
        .unwrap_or_else(|| {
            // SAFETY: getuid has no preconditions.
            let uid = unsafe { libc::getuid() };
            PathBuf::from(format!("/tmp/amb-hil-{uid}"))
        });
    dir.join(format!("{rig}.sock"))
}

/// The control thread: serves `source` until `stop` is set, then removes its socket.
pub struct OperatorServer {
    handle: JoinHandle<()>,
    stop: Arc<AtomicBool>,
    path: Option<PathBuf>,
}

fn private_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
        .map_err(|e| Error::io(dir, e))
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
                            if !a.is_empty() {
                                let written = answers
                                    .write_all(a.as_bytes())
                                    .and_then(|()| answers.write_all(b"\n"))
                                    .and_then(|()| answers.flush());
                                if let Err(e) = written {
                                    tracing::warn!("operator answers: {e}; no more answers");
                                    break;
                                }
                            }
                        }
                    })
                    .map_err(|e| Error::Run(format!("cannot start the control thread: {e}")))?;
                (h, None)
            }
            OperatorSource::Socket(path) => {
                if let Some(dir) = path.parent() {
                    private_dir(dir)?;
                }
                if UnixStream::connect(&path).is_ok() {
                    return Err(Error::Run(format!(
                        "{}: another emulator serves this control socket",
                        path.display()
                    )));
                }
                let _ = std::fs::remove_file(&path);
                let listener = UnixListener::bind(&path).map_err(|e| Error::io(&path, e))?;
                std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))
                    .map_err(|e| Error::io(&path, e))?;
                listener
                    .set_nonblocking(true)
                    .map_err(|e| Error::io(&path, e))?;
                let h = std::thread::Builder::new()
                    .name("amb-hil-control".into())
                    .spawn(move || serve_socket(&listener, &mut tx, &stop_t))
                    .map_err(|e| Error::Run(format!("cannot start the control thread: {e}")))?;
                tracing::info!("control socket: {}", path.display());
                (h, Some(path))
            }
        };
        Ok(OperatorServer { handle, stop, path })
    }

    /// The socket's path, if it serves one.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// Stops serving (a stdin reader ends at its next line or EOF) and removes the socket.
    pub fn finish(self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(p) = &self.path {
            let _ = self.handle.join();
            let _ = std::fs::remove_file(p);
        }
    }
}

/// One connection at a time, one answer per line; polls `stop` every 50 ms.
fn serve_socket(listener: &UnixListener, tx: &mut OperatorTx, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let _ = stream.set_nonblocking(false);
                let _ = stream.set_read_timeout(Some(Duration::from_millis(50)));
                let Ok(mut out) = stream.try_clone() else {
                    continue;
                };
                let mut reader = BufReader::new(stream);
                let mut line = String::new();
                while !stop.load(Ordering::Relaxed) {
                    line.clear();
                    match reader.read_line(&mut line) {
                        Ok(0) => break,
                        Ok(_) => {
                            let a = tx.handle(&line);
                            if !a.is_empty() && writeln!(out, "{a}").is_err() {
                                break;
                            }
                        }
                        Err(e)
                            if matches!(
                                e.kind(),
                                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                            ) => {}
                        Err(_) => break,
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(tx.handle(""), "");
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
