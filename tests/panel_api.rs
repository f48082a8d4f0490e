//! The live panel's API (docs/api.md) against a real session: the simulated controller and
//! the emulator in lock-step over the loopback with `--http` on a free port. What each
//! endpoint says, the stream, and every security rule with hostile clients: no token, a
//! wrong token, a wrong Origin, a wrong Host, an oversized body, a body where none belongs, a
//! slow client, 100 connections at once, a 9th stream client, an unknown fault — after each
//! the run goes on and the server still answers.

mod common;

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use amb_emu::panel::PanelConfig;
use amb_emu::runtime::sim_controller::PeerConfig;
use amb_emu::runtime::{LoopConfig, Pacing};
use amb_emu::session::{Bus, PanelSetup, Session};
use amb_rig::config::{load_rig, Source};
use amb_rig::scenario::Scenario;
use common::http;

const FAULTS: &str = r#"
[scenario]
name = "panel"
duration_s = 1.0
[speed]
start_hz = 5.0
[initial]
levitated = true
[[fault]]
name = "upper x offset"
kind = "sensor.offset"
target = "sensor.upper.x"
offset_m = 10e-6
"#;

struct Server {
    addr: SocketAddr,
    token: String,
    stop: Arc<AtomicBool>,
    run: Option<std::thread::JoinHandle<amb_rig::Result<amb_emu::session::Outcome>>>,
}

impl Server {
    fn start(edit: impl FnOnce(&mut PanelConfig)) -> Server {
        let mut config = PanelConfig::parse("127.0.0.1:0", false).unwrap();
        config.token_dir =
            Some(std::env::temp_dir().join(format!("amb-hil-panel-{}", std::process::id())));
        config.linger = Duration::from_secs(3);
        edit(&mut config);
        let (tx, rx) = mpsc::channel::<String>();
        let tx = Mutex::new(tx);
        let setup = PanelSetup {
            config,
            announce: Arc::new(move |p: &amb_emu::panel::PanelServer| {
                let _ = tx.lock().unwrap().send(p.url());
            }),
        };
        let stop = Arc::new(AtomicBool::new(false));
        let stop_run = stop.clone();
        let run = std::thread::spawn(move || {
            let rig = load_rig(
                &Path::new(env!("CARGO_MANIFEST_DIR")).join("hil/rsm.toml"),
                &[],
            )?;
            let sc = Scenario::from_source(&Source::inline("panel.toml", FAULTS))?;
            let mut cfg = LoopConfig::new(rig.loop_rate_hz);
            cfg.pacing = Pacing::LOCKSTEP;
            cfg.steps = 0;
            let mut session = Session::new(&rig, &sc, cfg, Bus::Loopback);
            session.controller = PeerConfig {
                speed_profile: Some(sc.clone()),
                ..PeerConfig::default()
            }
            .into();
            session.panel = Some(setup);
            session.stop = stop_run;
            session.run()
        });
        let url = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("the panel announces its URL");
        let (addr, token) = http::parse_panel_line(&format!("panel: {url}")).unwrap();
        Server {
            addr,
            token,
            stop,
            run: Some(run),
        }
    }

    fn host(&self) -> String {
        self.addr.to_string()
    }

    fn raw(&self, request: &[u8]) -> (u16, String) {
        http::raw(self.addr, request)
    }

    fn request(
        &self,
        method: &str,
        path: &str,
        headers: &[(&str, String)],
        body: &str,
    ) -> (u16, String) {
        http::request(self.addr, method, path, headers, body)
    }

    fn get(&self, path: &str) -> (u16, serde_json::Value) {
        let (c, b) = self.request("GET", path, &[], "");
        (
            c,
            serde_json::from_str(&b).unwrap_or(serde_json::Value::Null),
        )
    }

    fn post(&self, path: &str, token: Option<&str>) -> (u16, serde_json::Value) {
        let headers: Vec<(&str, String)> = token
            .map(|t| vec![("Authorization", format!("Bearer {t}"))])
            .unwrap_or_default();
        let (c, b) = self.request("POST", path, &headers, "");
        (
            c,
            serde_json::from_str(&b).unwrap_or(serde_json::Value::Null),
        )
    }

    /// The loop's step now. Right after a flood the server may still be closing the flood's
    /// connections (each frees its slot when it sees the client go): asked again until
    /// answered.
    fn step(&self) -> u64 {
        let t = Instant::now();
        loop {
            if let Some(n) = self.get("/api/status").1["step"].as_u64() {
                return n;
            }
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "the server stopped answering"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The run goes on: its step count grows.
    fn still_running(&self) {
        let a = self.step();
        let t = Instant::now();
        while self.step() <= a {
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "the loop stopped at step {a}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn finish(mut self) -> amb_emu::session::Outcome {
        self.stop.store(true, Ordering::Relaxed);
        self.run.take().unwrap().join().unwrap().unwrap()
    }
}

fn error_of(v: &serde_json::Value) -> &str {
    v["error"]
        .as_str()
        .unwrap_or_else(|| panic!("a JSON error, got {v}"))
}

#[test]
fn endpoints_say_what_the_loop_does_and_commands_take_effect() {
    let s = Server::start(|_| {});
    s.still_running();
    let (c, rig) = s.get("/api/rig");
    assert_eq!(c, 200);
    assert_eq!(rig["rig"], "rsm");
    assert_eq!(rig["sensors"], serde_json::json!(["lower", "upper"]));
    let cmin = rig["clearance_m"].as_f64().unwrap();
    assert!((rig["zone_limits_m"]["A/B"].as_f64().unwrap() - 0.3 * cmin).abs() < 1e-15);
    let names: Vec<&str> = rig["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names[0], "time");
    assert!(names.contains(&"sensor_upper_x") && names.contains(&"touchdown"));
    let (c, st) = s.get("/api/status");
    assert_eq!(c, 200);
    assert_eq!(st["running"], true);
    assert_eq!(st["supervisor"]["state"], "armed", "{st}");
    assert!(st["e2e"]["ok"].as_u64().unwrap() > 0);
    assert!(st["frames"]["in"].as_u64().unwrap() > 0);
    assert_eq!(
        st["speed_command_hz"], 5.0,
        "the controller commands the scenario's speed: {st}"
    );
    // The supervision's live figures, read against the rig's limits.
    let lim = &rig["supervision"];
    let link = &st["supervisor"]["link"];
    assert_eq!(link["state"], "valid", "{st}");
    let (ok, bad) = (
        link["ok"].as_u64().unwrap(),
        link["errors"].as_u64().unwrap(),
    );
    assert!(
        ok > 0 && ok + bad <= lim["window"].as_u64().unwrap(),
        "{st}"
    );
    let heartbeat = st["supervisor"]["heartbeat_age_s"]
        .as_f64()
        .expect("a heartbeat");
    assert!(
        heartbeat <= lim["heartbeat_timeout_s"].as_f64().unwrap(),
        "{st}"
    );
    assert_eq!(
        st["supervisor"]["controller_rate_hz"], st["rate_hz"],
        "{st}"
    );
    assert!(
        st["loop"]["loop_delay_us"]["p50"].as_f64().unwrap() > 0.0,
        "{st}"
    );
    // The bus: every frame of the rsm set takes 48–79 µs on its wire (`amb-hil check`'s
    // table), and the loop's two frames fill 66 % of a period.
    let frames = st["frames"]["in"].as_f64().unwrap() + st["frames"]["out"].as_f64().unwrap();
    let per_frame_s = st["bus"]["wire_s"].as_f64().unwrap() / frames;
    assert!((40e-6..80e-6).contains(&per_frame_s), "{per_frame_s} {st}");
    let load = st["bus"]["load"].as_f64().unwrap();
    assert!((0.3..1.0).contains(&load), "{st}");
    assert_eq!(
        rig["bitrates"],
        serde_json::json!({"nominal": 1e6, "data": 8e6})
    );
    // A fault by name, started with the token, shows in /api/faults and /api/status.
    let (c, f) = s.get("/api/faults");
    assert_eq!((c, f[0]["active"].clone()), (200, serde_json::json!(false)));
    let (c, ok) = s.post("/api/faults/upper%20x%20offset/start", Some(&s.token));
    assert_eq!(c, 202, "{ok}");
    let t = Instant::now();
    while s.get("/api/faults").1[0]["active"] != true {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "the fault never became active"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        s.get("/api/status").1["faults_active"],
        serde_json::json!(["upper x offset"])
    );
    assert_eq!(s.post("/api/faults/0/clear", Some(&s.token)).0, 202);
    // The operator's trip and re-arm.
    assert_eq!(s.post("/api/trip", Some(&s.token)).0, 202);
    let t = Instant::now();
    while s.get("/api/status").1["supervisor"]["trip_cause"] != "operator" {
        assert!(t.elapsed() < Duration::from_secs(20), "no operator trip");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(s.post("/api/rearm", Some(&s.token)).0, 202);
    // Metrics: the counters the status says.
    let (c, m) = s.request("GET", "/metrics", &[], "");
    assert_eq!(c, 200);
    assert!(
        m.contains("amb_hil_trips_total{cause=\"operator\"} 1"),
        "{m}"
    );
    assert!(m.contains("# TYPE amb_hil_compute_seconds histogram"));
    assert!(m.contains("amb_hil_speed_command_hertz 5.0"), "{m}");
    assert!(
        m.contains("amb_hil_frames_total{outcome=\"received\"}"),
        "{m}"
    );
    // The summary only once the run has ended; then it is the run's.
    let (c, e) = s.get("/api/summary");
    assert_eq!(c, 409, "{e}");
    let stop = s.stop.clone();
    stop.store(true, Ordering::Relaxed);
    let t = Instant::now();
    let summary = loop {
        let (c, v) = s.get("/api/summary");
        if c == 200 {
            break v;
        }
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "no summary after the end"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(s.get("/api/status").1["running"], false);
    let outcome = s.finish();
    assert_eq!(summary["steps"], outcome.summary.steps);
    assert_eq!(summary["watchdog_trips"], 1);
}

#[test]
fn the_stream_gives_every_channel_in_sequence_and_ends_with_the_run() {
    use futures_util::{SinkExt, StreamExt};
    let s = Server::start(|_| {});
    let rig = s.get("/api/rig").1;
    let width = rig["channels"].as_array().unwrap().len();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let url = format!("ws://{}/api/stream?rate=20", s.addr);
        let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
        let hello: serde_json::Value = match ws.next().await.unwrap().unwrap() {
            tokio_tungstenite::tungstenite::Message::Text(t) => serde_json::from_str(&t).unwrap(),
            m => panic!("{m:?}"),
        };
        assert_eq!(hello["type"], "hello");
        assert_eq!(
            hello["channels"], rig["channels"],
            "the stream's channels are the rig's"
        );
        let mut next_seq = None;
        let mut rows = 0usize;
        let mut lost = 0u64;
        while rows < 500 {
            let msg = tokio::time::timeout(Duration::from_secs(30), ws.next())
                .await
                .unwrap()
                .unwrap()
                .unwrap();
            let v: serde_json::Value = serde_json::from_str(msg.to_text().unwrap()).unwrap();
            assert_eq!(v["type"], "samples", "{v}");
            let seq = v["seq"].as_u64().unwrap();
            let l = v["lost"].as_u64().unwrap();
            if let Some(n) = next_seq {
                assert_eq!(seq, n + l, "the gap in seq is what `lost` says");
            }
            lost += l;
            let batch = v["rows"].as_array().unwrap();
            for r in batch {
                assert_eq!(r.as_array().unwrap().len(), width);
            }
            // Time advances by the decimation from row to row.
            let times: Vec<f64> = batch.iter().map(|r| r[0].as_f64().unwrap()).collect();
            assert!(times.windows(2).all(|w| w[1] > w[0]), "{times:?}");
            next_seq = Some(seq + batch.len() as u64);
            rows += batch.len();
        }
        assert_eq!(lost, 0, "a client that keeps up loses nothing");
        let _ = ws
            .send(tokio_tungstenite::tungstenite::Message::Ping(vec![].into()))
            .await;
        s.stop.store(true, Ordering::Relaxed);
        let t = Instant::now();
        loop {
            let Some(Ok(m)) = tokio::time::timeout(Duration::from_secs(30), ws.next())
                .await
                .unwrap()
            else {
                panic!("closed without saying the end");
            };
            if let Ok(text) = m.to_text() {
                if text.contains("\"end\"") {
                    break;
                }
            }
            assert!(t.elapsed() < Duration::from_secs(30));
        }
    });
    s.finish();
}

#[test]
fn hostile_requests_get_their_4xx_and_the_run_goes_on() {
    let s = Server::start(|c| {
        c.limits.header_timeout = Duration::from_millis(500);
    });
    let host = s.host();
    // No token, a wrong token.
    let (c, e) = s.post("/api/trip", None);
    assert_eq!(c, 401, "{e}");
    assert!(error_of(&e).contains("Bearer"));
    let (c, e) = s.post("/api/trip", Some("0123"));
    assert_eq!((c, error_of(&e)), (401, "wrong token"));
    // Another site's page, with the right token even.
    let (c, b) = s.request(
        "POST",
        "/api/trip",
        &[
            ("Origin", "http://evil.example".into()),
            ("Authorization", format!("Bearer {}", s.token)),
        ],
        "",
    );
    assert_eq!(c, 403, "{b}");
    let (c, b) = s.request(
        "GET",
        "/api/stream",
        &[
            ("Origin", "http://evil.example".into()),
            ("Upgrade", "websocket".into()),
            ("Connection", "Upgrade".into()),
            ("Sec-WebSocket-Version", "13".into()),
            ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ==".into()),
        ],
        "",
    );
    assert_eq!(c, 403, "{b}");
    // The page's own origin may command.
    let (c, b) = s.request(
        "POST",
        "/api/faults/0/clear",
        &[
            ("Origin", format!("http://{host}")),
            ("Authorization", format!("Bearer {}", s.token)),
        ],
        "",
    );
    assert_eq!(c, 202, "{b}");
    // A rebinding host name, and none.
    let (c, b) = s.request("GET", "/api/status", &[("Host", "evil.example".into())], "");
    assert_eq!(c, 403, "{b}");
    let (c, _) = s.raw(b"GET /api/status HTTP/1.0\r\n\r\n");
    assert_eq!(c, 400);
    // A body over the limit; a body where a command takes none (malformed JSON).
    let big = "x".repeat(5000);
    let (c, _) = s.request(
        "POST",
        "/api/trip",
        &[("Authorization", format!("Bearer {}", s.token))],
        &big,
    );
    assert_eq!(c, 413);
    let (c, e) = s.request(
        "POST",
        "/api/trip",
        &[
            ("Authorization", format!("Bearer {}", s.token)),
            ("Content-Type", "application/json".into()),
        ],
        "{\"not json",
    );
    assert_eq!(c, 400, "{e}");
    // Unknown things.
    let (c, e) = s.post("/api/faults/nope/start", Some(&s.token));
    assert_eq!(c, 404);
    assert!(error_of(&e).contains("no fault `nope`"));
    let (c, _) = s.post("/api/faults/0/explode", Some(&s.token));
    assert_eq!(c, 404);
    let (c, _) = s.get("/api/nothing");
    assert_eq!(c, 404);
    let (c, _) = s.raw(b"\x16\x03\x01 not http at all\r\n\r\n");
    assert!(c == 400 || c == 0, "{c}");
    let (c, _) = s.get("/api/stream?rate=1000");
    assert_eq!(c, 400);
    // A slow client: its headers never complete; it is cut off, the rest served.
    let mut slow = TcpStream::connect(s.addr).unwrap();
    slow.write_all(b"GET /api/status HTTP/1.1\r\nHost: ")
        .unwrap();
    slow.set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let t = Instant::now();
    let mut buf = [0u8; 256];
    let n = slow.read(&mut buf).unwrap_or(0);
    assert!(
        t.elapsed() < Duration::from_secs(15),
        "the slow client was cut off"
    );
    let _ = n;
    assert_eq!(s.get("/api/status").0, 200);
    // 100 connections at once: the server stays up and serves the next request.
    let held: Vec<TcpStream> = (0..100)
        .filter_map(|_| TcpStream::connect(s.addr).ok())
        .collect();
    drop(held);
    s.still_running();
    assert_eq!(s.get("/api/status").0, 200);
    s.finish();
}

#[test]
fn a_ninth_stream_client_is_refused_with_503() {
    let s = Server::start(|_| {});
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let url = format!("ws://{}/api/stream", s.addr);
        let mut held = Vec::new();
        for _ in 0..8 {
            held.push(tokio_tungstenite::connect_async(&url).await.unwrap().0);
        }
        match tokio_tungstenite::connect_async(&url).await {
            Err(tokio_tungstenite::tungstenite::Error::Http(r)) => assert_eq!(r.status(), 503),
            other => panic!("a 9th client: {:?}", other.map(|_| ())),
        }
        drop(held);
        // Their slots come back.
        let t = Instant::now();
        loop {
            if tokio_tungstenite::connect_async(&url).await.is_ok() {
                break;
            }
            assert!(t.elapsed() < Duration::from_secs(20));
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    });
    s.finish();
}

#[test]
fn a_non_loopback_address_needs_allow_remote() {
    let e = PanelConfig::parse("0.0.0.0:8686", false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--http-allow-remote") && e.contains("ssh -L"),
        "{e}"
    );
    assert!(PanelConfig::parse("0.0.0.0:8686", true).is_ok());
    assert!(PanelConfig::parse("localhost", false).is_err());
    let c = PanelConfig::parse("127.0.0.1:0", false).unwrap();
    assert!(
        !format!("{c:?}").contains(&c.token),
        "Debug never shows the token"
    );
    assert_eq!(c.token.len(), 64);
}

/// What the server answers validates against the JSON Schemas of `docs/api/` (Python's
/// `jsonschema`), and `/metrics` parses with the Prometheus Python client's parsers (the
/// OpenMetrics one and the classic text one), to the figures the status gives.
#[test]
fn answers_validate_against_the_documented_schemas_and_metrics_parse() {
    use futures_util::StreamExt;
    let Some(python) =
        common::tools::python_or_skip("answers_validate_against_the_documented_schemas")
    else {
        return;
    };
    let s = Server::start(|_| {});
    s.still_running();
    let data = std::env::temp_dir().join(format!("amb-hil-api-schema-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    std::fs::create_dir_all(&data).unwrap();
    let put = |name: &str, v: &serde_json::Value| {
        std::fs::write(data.join(format!("{name}.json")), v.to_string()).unwrap()
    };
    put("status-running", &s.get("/api/status").1);
    put("rig-0", &s.get("/api/rig").1);
    put("faults-0", &s.get("/api/faults").1);
    put("answer-ok", &s.post("/api/trip", Some(&s.token)).1);
    put("answer-unauthorized", &s.post("/api/trip", None).1);
    put("answer-not-found", &s.get("/api/nothing").1);
    let t = Instant::now();
    while s.get("/api/status").1["supervisor"]["trip_cause"] != "operator" {
        assert!(t.elapsed() < Duration::from_secs(20), "no trip");
        std::thread::sleep(Duration::from_millis(20));
    }
    put("status-after-a-trip", &s.get("/api/status").1);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let url = format!("ws://{}/api/stream?rate=30", s.addr);
        let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
        for k in 0..4 {
            let m = ws.next().await.unwrap().unwrap();
            let v: serde_json::Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
            put(&format!("stream-{k}"), &v);
        }
    });
    let (c, metrics) = s.request("GET", "/metrics", &[], "");
    assert_eq!(c, 200);
    std::fs::write(data.join("metrics.txt"), &metrics).unwrap();
    let status = s.get("/api/status").1;
    let script = r#"
import json, pathlib, sys
from jsonschema import Draft202012Validator
from referencing import Registry, Resource
from prometheus_client.openmetrics.parser import text_string_to_metric_families as openmetrics
from prometheus_client.parser import text_string_to_metric_families as classic
docs, data = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
schemas = {p.name[:-len(".schema.json")]: json.loads(p.read_text()) for p in docs.glob("*.schema.json")}
registry = Registry().with_resources([(s["$id"], Resource.from_contents(s)) for s in schemas.values()])
checked = 0
for f in sorted(data.glob("*.json")):
    schema = schemas[f.name.split("-")[0]]
    Draft202012Validator.check_schema(schema)
    errors = list(Draft202012Validator(schema, registry=registry).iter_errors(json.loads(f.read_text())))
    if errors:
        sys.exit(f"{f.name}: {errors[0].message} at {list(errors[0].path)}")
    checked += 1
text = (data / "metrics.txt").read_text()
samples = [[s.name, s.labels, s.value] for fam in openmetrics(text) for s in fam.samples]
names = sorted({fam.name for fam in classic(text)})
print(json.dumps({"checked": checked, "samples": samples, "classic": names}))
"#;
    let out = std::process::Command::new(python)
        .args(["-c", script])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/api"))
        .arg(&data)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["checked"], 11, "{v}");
    let sample = |name: &str, label: Option<(&str, &str)>| -> f64 {
        v["samples"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s[0] == name && label.is_none_or(|(k, l)| s[1][k] == l))
            .unwrap_or_else(|| panic!("no sample {name} {label:?} in {v}"))[2]
            .as_f64()
            .unwrap()
    };
    assert_eq!(
        sample("amb_hil_trips_total", Some(("cause", "operator"))),
        1.0
    );
    assert_eq!(sample("amb_hil_speed_command_hertz", None), 5.0);
    let state = sample("amb_hil_supervisor_state", None);
    assert!(
        (0.0..=3.0).contains(&state) && state.fract() == 0.0,
        "{state}"
    );
    assert!(sample("amb_hil_compute_seconds_count", None) > 0.0);
    assert!(sample("amb_hil_loop_delay_seconds_count", None) > 0.0);
    assert!(sample("amb_hil_bus_wire_seconds_total", None) > 0.0);
    assert!(
        sample("amb_hil_frames_total", Some(("outcome", "received")))
            <= status["frames"]["in"].as_f64().unwrap()
    );
    let classic = v["classic"].to_string();
    for name in [
        "amb_hil_frames",
        "amb_hil_wakeup_latency_seconds",
        "amb_hil_speed_hertz",
        "amb_hil_loop_delay_seconds",
        "amb_hil_bus_wire_seconds",
    ] {
        assert!(classic.contains(name), "{name} in {classic}");
    }
    let _ = std::fs::remove_dir_all(&data);
    s.finish();
}
