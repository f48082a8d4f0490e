//! The operator's control socket: a unix stream socket (mode 0600 in a 0700 directory) that
//! survives its users. It serves up to [`MAX_CLIENTS`] clients at once, one thread each; one
//! more is answered `error: busy: N clients at most` and closed. A line longer than
//! [`MAX_LINE_BYTES`] is answered with an error and its connection closed (it is never read
//! whole into memory); a line that is not UTF-8, an empty line and an unknown command are
//! answered with an error line; a client that sends no command for [`IDLE_TIMEOUT`] is told so
//! and closed. If the listener fails (an accept error, its socket file removed or replaced),
//! the accepting thread logs an ERROR and creates it again at the same path.
//!
//! Every client's command goes through the one [`OperatorTx`] under a mutex that only these
//! threads take; the loop thread sees nothing but the lock-free queue behind it.

use std::io::{Read, Write};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::operator::OperatorTx;
use crate::{Error, Result};

/// Clients served at once; one more is answered `busy` and closed.
pub const MAX_CLIENTS: usize = 8;

/// Longest command line, bytes (without its newline); a longer one closes the connection.
pub const MAX_LINE_BYTES: usize = 4096;

/// A client that sends no command for this long is closed.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(30);

/// How often the threads look at the stop flag (and the listener at its socket file).
const POLL: Duration = Duration::from_millis(50);

/// Longest wait for a client to take an answer; a client that does not read is closed.
const WRITE_TIMEOUT: Duration = Duration::from_secs(2);

/// Wait before the listener is created again after an accept error or a failed bind.
const REBIND_WAIT: Duration = Duration::from_secs(1);

/// Bytes read from a client at a time.
const CHUNK_BYTES: usize = 1024;

/// The limits of a control socket (tests shorten the idle timeout).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SocketLimits {
    /// Clients served at once.
    pub max_clients: usize,
    /// Longest command line, bytes.
    pub max_line_bytes: usize,
    /// A client without a command for this long is closed.
    pub idle_timeout: Duration,
}

impl Default for SocketLimits {
    fn default() -> SocketLimits {
        SocketLimits {
            max_clients: MAX_CLIENTS,
            max_line_bytes: MAX_LINE_BYTES,
            idle_timeout: IDLE_TIMEOUT,
        }
    }
}

/// A listener bound at its path, with the identity (device, inode) of its socket file.
struct Bound {
    listener: UnixListener,
    file_id: (u64, u64),
}

fn file_id(path: &Path) -> Option<(u64, u64)> {
    std::fs::symlink_metadata(path)
        .ok()
        .map(|m| (m.dev(), m.ino()))
}

fn private_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
        .map_err(|e| Error::io(dir, e))
}

impl Bound {
    /// Binds `path` (in a 0700 directory, the socket 0600, non-blocking); refuses a path
    /// another emulator serves, replaces a stale socket file.
    fn at(path: &Path) -> Result<Bound> {
        if let Some(dir) = path.parent() {
            private_dir(dir)?;
        }
        if UnixStream::connect(path).is_ok() {
            return Err(Error::Run(format!(
                "{}: another emulator serves this control socket",
                path.display()
            )));
        }
        let _ = std::fs::remove_file(path);
        let listener = UnixListener::bind(path).map_err(|e| Error::io(path, e))?;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
            .map_err(|e| Error::io(path, e))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| Error::io(path, e))?;
        let file_id = file_id(path)
            .ok_or_else(|| Error::io(path, std::io::Error::from(std::io::ErrorKind::NotFound)))?;
        Ok(Bound { listener, file_id })
    }

    /// Why nobody can reach this listener at `path` any more, if so.
    fn lost(&self, path: &Path) -> Option<&'static str> {
        match file_id(path) {
            None => Some("its socket file is gone"),
            Some(id) if id != self.file_id => Some("its socket file was replaced"),
            Some(_) => None,
        }
    }
}

/// The accepting thread's state: the listener (None while it is being created again), the
/// client threads and their count.
struct Acceptor {
    path: PathBuf,
    bound: Option<Bound>,
    limits: SocketLimits,
    tx: Arc<Mutex<OperatorTx>>,
    stop: Arc<AtomicBool>,
    clients: Vec<JoinHandle<()>>,
    active: Arc<AtomicUsize>,
}

/// Binds the socket at `path` and starts its accepting thread; the thread ends when `stop` is
/// set, after its clients, and removes its socket file.
pub(super) fn start(
    path: &Path,
    tx: OperatorTx,
    limits: SocketLimits,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>> {
    let acceptor = Acceptor {
        path: path.to_owned(),
        bound: Some(Bound::at(path)?),
        limits,
        tx: Arc::new(Mutex::new(tx)),
        stop,
        clients: Vec::new(),
        active: Arc::new(AtomicUsize::new(0)),
    };
    std::thread::Builder::new()
        .name("amb-hil-control".into())
        .spawn(move || acceptor.serve())
        .map_err(|e| Error::Run(format!("cannot start the control thread: {e}")))
}

impl Acceptor {
    fn serve(mut self) {
        while !self.stop.load(Ordering::Relaxed) {
            self.clients.retain(|c| !c.is_finished());
            match self.bound.as_ref() {
                None => self.bind_again(),
                Some(b) => match b.lost(&self.path) {
                    Some(why) => self.drop_listener(why),
                    None => self.accept_next(),
                },
            }
        }
        for c in self.clients.drain(..) {
            let _ = c.join();
        }
        if let Some(b) = &self.bound {
            if b.lost(&self.path).is_none() {
                let _ = std::fs::remove_file(&self.path);
            }
        }
    }

    fn accept_next(&mut self) {
        let Some(b) = &self.bound else { return };
        match b.listener.accept() {
            Ok((stream, _)) => self.admit(stream),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                self.drop_listener(&format!("accept failed: {e}"));
                std::thread::sleep(REBIND_WAIT);
            }
        }
    }

    fn drop_listener(&mut self, why: &str) {
        tracing::error!(
            "control socket {}: {why}; creating it again",
            self.path.display()
        );
        self.bound = None;
    }

    fn bind_again(&mut self) {
        match Bound::at(&self.path) {
            Ok(b) => {
                tracing::info!("control socket {} created again", self.path.display());
                self.bound = Some(b);
            }
            Err(e) => {
                tracing::error!("control socket: {e}; trying again in {REBIND_WAIT:?}");
                std::thread::sleep(REBIND_WAIT);
            }
        }
    }

    /// Serves `stream` on a thread of its own, or answers `busy` at the limit.
    fn admit(&mut self, stream: UnixStream) {
        let max = self.limits.max_clients;
        if self.active.load(Ordering::Relaxed) >= max {
            let mut client = Client::new(stream, self.limits);
            client.answer(&format!("error: busy: {max} clients at most"));
            return;
        }
        let guard = ActiveGuard::new(&self.active);
        let (tx, stop, limits) = (self.tx.clone(), self.stop.clone(), self.limits);
        let spawned = std::thread::Builder::new()
            .name("amb-hil-control-client".into())
            .spawn(move || {
                let _guard = guard;
                Client::new(stream, limits).serve(&tx, &stop);
            });
        match spawned {
            Ok(h) => self.clients.push(h),
            Err(e) => tracing::error!("control socket: cannot serve a client: {e}"),
        }
    }
}

/// Counts a client thread as active while it lives.
struct ActiveGuard(Arc<AtomicUsize>);

impl ActiveGuard {
    fn new(active: &Arc<AtomicUsize>) -> ActiveGuard {
        active.fetch_add(1, Ordering::Relaxed);
        ActiveGuard(active.clone())
    }
}

impl Drop for ActiveGuard {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// What a client's bytes held next.
#[derive(Debug, PartialEq, Eq)]
enum Received {
    /// A whole line, without its newline.
    Line(Vec<u8>),
    /// A line longer than the limit (whole or not).
    TooLong,
    /// No whole line yet.
    Partial,
}

/// A client's bytes not yet taken as lines: never more than the line limit and one chunk.
struct LineBuffer {
    pending: Vec<u8>,
    max_line_bytes: usize,
}

impl LineBuffer {
    fn new(max_line_bytes: usize) -> LineBuffer {
        LineBuffer {
            pending: Vec::with_capacity(max_line_bytes + CHUNK_BYTES),
            max_line_bytes,
        }
    }

    fn push(&mut self, bytes: &[u8]) {
        self.pending.extend_from_slice(bytes);
    }

    fn next(&mut self) -> Received {
        match self.pending.iter().position(|&b| b == b'\n') {
            Some(i) if i > self.max_line_bytes => Received::TooLong,
            Some(i) => {
                let line = self.pending[..i].to_vec();
                self.pending.drain(..=i);
                Received::Line(line)
            }
            None if self.pending.len() > self.max_line_bytes => Received::TooLong,
            None => Received::Partial,
        }
    }
}

/// One connection: its stream, its limits and its unread bytes.
struct Client {
    stream: UnixStream,
    limits: SocketLimits,
    lines: LineBuffer,
    last_command: Instant,
}

impl Client {
    fn new(stream: UnixStream, limits: SocketLimits) -> Client {
        let _ = stream.set_nonblocking(false);
        let _ = stream.set_read_timeout(Some(POLL));
        let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
        Client {
            stream,
            limits,
            lines: LineBuffer::new(limits.max_line_bytes),
            last_command: Instant::now(),
        }
    }

    /// Writes one answer line; `false` when the client cannot take it.
    fn answer(&mut self, line: &str) -> bool {
        writeln!(self.stream, "{line}").is_ok()
    }

    /// Answers each line until the client leaves, breaks a limit or the server stops.
    fn serve(mut self, tx: &Mutex<OperatorTx>, stop: &AtomicBool) {
        let mut chunk = [0u8; CHUNK_BYTES];
        while !stop.load(Ordering::Relaxed) {
            if !self.answer_lines(tx) {
                return;
            }
            if self.last_command.elapsed() >= self.limits.idle_timeout {
                let s = self.limits.idle_timeout.as_secs_f64();
                self.answer(&format!("error: no command for {s} s; closing"));
                return;
            }
            match self.stream.read(&mut chunk) {
                Ok(0) => return,
                Ok(n) => self.lines.push(&chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(_) => return,
            }
        }
    }

    /// Answers every whole line received; `false` when the connection is to close.
    fn answer_lines(&mut self, tx: &Mutex<OperatorTx>) -> bool {
        loop {
            match self.lines.next() {
                Received::Partial => return true,
                Received::TooLong => {
                    let max = self.limits.max_line_bytes;
                    self.answer(&format!("error: a line longer than {max} bytes; closing"));
                    return false;
                }
                Received::Line(bytes) => {
                    self.last_command = Instant::now();
                    let a = match std::str::from_utf8(&bytes) {
                        Ok(line) => tx
                            .lock()
                            .unwrap_or_else(PoisonError::into_inner)
                            .handle(line),
                        Err(_) => "error: not UTF-8 text (help lists the commands)".into(),
                    };
                    if !self.answer(&a) {
                        return false;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_split_and_bounded() {
        let mut b = LineBuffer::new(8);
        b.push(b"status\nfau");
        assert_eq!(b.next(), Received::Line(b"status".to_vec()));
        assert_eq!(b.next(), Received::Partial);
        b.push(b"lts\n12345678\n");
        assert_eq!(b.next(), Received::Line(b"faults".to_vec()));
        assert_eq!(b.next(), Received::Line(b"12345678".to_vec()));
        b.push(b"123456789\n");
        assert_eq!(b.next(), Received::TooLong, "9 bytes and its newline");
        let mut b = LineBuffer::new(8);
        b.push(b"123456789");
        assert_eq!(b.next(), Received::TooLong, "9 bytes and no newline yet");
    }
}
