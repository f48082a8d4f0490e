//! N WebSocket clients of the live panel's stream (`/api/stream`), for `hil/bench-latency`:
//! each connects (retrying while the emulator starts), takes every message until the run
//! ends, and the program prints one line per client: messages, rows, rows lost.
//!
//!   cargo run --release --example panel_clients -- 127.0.0.1:8686 4 60

use futures_util::StreamExt;
use std::time::{Duration, Instant};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(addr), n, rate) = (
        args.get(1),
        args.get(2).and_then(|a| a.parse().ok()).unwrap_or(4usize),
        args.get(3).and_then(|a| a.parse().ok()).unwrap_or(60u32),
    ) else {
        eprintln!("usage: panel_clients ADDR [CLIENTS] [RATE]");
        std::process::exit(2);
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("a tokio runtime");
    let url = format!("ws://{addr}/api/stream?rate={rate}");
    let results = rt.block_on(async move {
        let tasks: Vec<_> = (0..n)
            .map(|_| {
                let url = url.clone();
                tokio::spawn(async move {
                    let t = Instant::now();
                    let mut ws = loop {
                        match tokio_tungstenite::connect_async(&url).await {
                            Ok((ws, _)) => break ws,
                            Err(e) if t.elapsed() > Duration::from_secs(30) => {
                                return Err(format!("{url}: {e}"));
                            }
                            Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
                        }
                    };
                    let (mut messages, mut rows, mut lost) = (0u64, 0u64, 0u64);
                    while let Some(Ok(m)) = ws.next().await {
                        let Ok(text) = m.to_text() else { continue };
                        let v: serde_json::Value = serde_json::from_str(text).unwrap_or_default();
                        messages += 1;
                        rows += v["rows"].as_array().map_or(0, |r| r.len() as u64);
                        lost += v["lost"].as_u64().unwrap_or(0);
                        if v["type"] == "end" {
                            break;
                        }
                    }
                    Ok((messages, rows, lost))
                })
            })
            .collect();
        let mut out = Vec::new();
        for t in tasks {
            out.push(t.await.unwrap_or_else(|e| Err(e.to_string())));
        }
        out
    });
    let mut failed = false;
    for (k, r) in results.iter().enumerate() {
        match r {
            Ok((m, rows, lost)) => println!("client {k}: {m} messages, {rows} rows, {lost} lost"),
            Err(e) => {
                failed = true;
                println!("client {k}: {e}");
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
