//! A plain HTTP/1.1 client over a TCP socket for the live panel's tests: the request is sent
//! as written (so a test can also send what no client library would), the answer read to
//! the end.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// Sends `request` as is to `addr`; the status (0 when there was none) and the body.
pub fn raw(addr: SocketAddr, request: &[u8]) -> (u16, String) {
    let Ok(mut s) = TcpStream::connect(addr) else {
        return (0, String::new());
    };
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    if s.write_all(request).is_err() {
        return (0, String::new());
    }
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf).to_string();
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text
        .split_once("\r\n\r\n")
        .map_or(String::new(), |b| b.1.to_string());
    (status, body)
}

/// `METHOD path` with `headers` (a `Host` naming `addr` unless given) and `body`.
pub fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, String)],
    body: &str,
) -> (u16, String) {
    let mut r = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        r += &format!("Host: {addr}\r\n");
    }
    for (k, v) in headers {
        r += &format!("{k}: {v}\r\n");
    }
    if !body.is_empty() || method == "POST" {
        r += &format!("Content-Length: {}\r\n", body.len());
    }
    r += "\r\n";
    r += body;
    raw(addr, r.as_bytes())
}

/// `GET path` as JSON (Null when the body is not JSON).
pub fn get_json(addr: SocketAddr, path: &str) -> (u16, serde_json::Value) {
    let (c, b) = request(addr, "GET", path, &[], "");
    (
        c,
        serde_json::from_str(&b).unwrap_or(serde_json::Value::Null),
    )
}

/// The address and token of a panel URL line (`panel: http://ADDR/#token=T`).
pub fn parse_panel_line(line: &str) -> Option<(SocketAddr, String)> {
    let rest = line.trim().strip_prefix("panel: http://")?;
    let (addr, token) = rest.split_once("/#token=")?;
    Some((addr.parse().ok()?, token.to_string()))
}
