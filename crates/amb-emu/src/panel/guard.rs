//! The checks every request passes before a handler sees it.
//!
//! - `Host` must name this listener: `localhost:PORT`, or an IP literal with this port that
//!   is the bound address (any, when bound to the unspecified address). A name that resolves
//!   here by a DNS trick (rebinding) is refused, since it is neither.
//! - A `POST` or a WebSocket upgrade that carries an `Origin` must come from `http://` + such a
//!   host: another site's page in the operator's browser can neither command nor listen.
//!   Programs that send no `Origin` (curl, tests) pass, and still need the token to command.
//! - A `POST` needs `Authorization: Bearer <token>`, compared in constant time.
//!
//! Every refusal is a JSON error line with its status.

use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{header, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::Shared;

/// The host names of a listener.
#[derive(Debug, Clone)]
pub struct Hosts {
    addr: SocketAddr,
}

impl Hosts {
    /// The names of the listener bound to `addr`.
    pub fn of(addr: SocketAddr) -> Hosts {
        Hosts { addr }
    }

    /// Whether `host` (a `Host` header's value, `name:port`) names this listener.
    pub fn allows(&self, host: &str) -> bool {
        let port = self.addr.port();
        if let Some(p) = host.strip_prefix("localhost:") {
            return p.parse() == Ok(port);
        }
        match host.parse::<SocketAddr>() {
            Ok(a) => {
                a.port() == port
                    && (self.addr.ip().is_unspecified() || same_ip(a.ip(), self.addr.ip()))
            }
            Err(_) => false,
        }
    }

    /// Whether `origin` (an `Origin` header's value) is a page served by this listener.
    pub fn allows_origin(&self, origin: &str) -> bool {
        origin
            .strip_prefix("http://")
            .is_some_and(|h| self.allows(h))
    }
}

fn same_ip(a: IpAddr, b: IpAddr) -> bool {
    a == b || (a.is_loopback() && b.is_loopback())
}

/// A JSON error with its status.
pub(super) fn refuse(status: StatusCode, message: impl Into<String>) -> Response {
    let body = serde_json::json!({ "error": message.into() }).to_string();
    (status, [(header::CONTENT_TYPE, "application/json")], body).into_response()
}

/// Constant-time comparison of two byte strings (the token): the time depends on the
/// lengths only.
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

/// The middleware: the checks of the module doc, then the handler.
pub(super) async fn check(State(s): State<Arc<Shared>>, req: Request, next: Next) -> Response {
    let h = req.headers();
    let host = h.get(header::HOST).and_then(|v| v.to_str().ok());
    match host {
        Some(host) if s.hosts.allows(host) => {}
        Some(_) => return refuse(StatusCode::FORBIDDEN, "Host does not name this server"),
        None => return refuse(StatusCode::BAD_REQUEST, "no Host header"),
    }
    let upgrade = h
        .get(header::UPGRADE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.eq_ignore_ascii_case("websocket"));
    let post = req.method() == Method::POST;
    if post || upgrade {
        if let Some(origin) = h.get(header::ORIGIN) {
            let ok = origin.to_str().is_ok_and(|o| s.hosts.allows_origin(o));
            if !ok {
                return refuse(StatusCode::FORBIDDEN, "Origin is not this server's page");
            }
        }
    }
    if post {
        let given = h
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        match given {
            Some(t) if same_secret(t.trim().as_bytes(), s.token.as_bytes()) => {}
            Some(_) => return refuse(StatusCode::UNAUTHORIZED, "wrong token"),
            None => {
                return refuse(
                    StatusCode::UNAUTHORIZED,
                    "commands need Authorization: Bearer <token> (the panel URL's #token=…)",
                )
            }
        }
    }
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_are_this_listener_and_nothing_else() {
        let h = Hosts::of("127.0.0.1:8686".parse().unwrap());
        assert!(h.allows("127.0.0.1:8686"));
        assert!(h.allows("localhost:8686"));
        assert!(h.allows("[::1]:8686"), "loopback is loopback");
        assert!(!h.allows("localhost:8687"));
        assert!(!h.allows("127.0.0.1"));
        assert!(!h.allows("evil.example:8686"), "a rebinding name");
        assert!(!h.allows("192.168.1.4:8686"));
        let any = Hosts::of("0.0.0.0:9000".parse().unwrap());
        assert!(any.allows("192.168.1.4:9000"));
        assert!(!any.allows("bench.example:9000"));
        assert!(h.allows_origin("http://localhost:8686"));
        assert!(!h.allows_origin("https://localhost:8686"));
        assert!(!h.allows_origin("http://evil.example:8686"));
        assert!(!h.allows_origin("null"));
    }

    #[test]
    fn secrets_compare_whole() {
        assert!(same_secret(b"abc", b"abc"));
        assert!(!same_secret(b"abc", b"abd"));
        assert!(!same_secret(b"abc", b"abcd"));
        assert!(!same_secret(b"", b"a"));
    }
}
