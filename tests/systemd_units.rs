//! The systemd side of a bench PC, checked with this machine's systemd: `hil/install` into a
//! temporary prefix (no root, nothing outside it), then `systemd-analyze verify` on every
//! installed unit and on an instance of each template (clean: not one line of complaint —
//! `verify` exits 0 even for an unknown key, so its output is what is checked),
//! `systemd-analyze security --offline=true` on the services (the exposure is printed and must
//! be at most [`MAX_EXPOSURE`]), the systemd-networkd files' keys against the ones this
//! systemd-networkd knows, the installed rig loading, and `hil/uninstall` taking it all away.
//!
//! Without systemd-analyze the tests print `SKIPPED: …`, except under `CI=true`, where they
//! fail (`hil/setup` installs it).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_amb-hil");
/// The bound on `systemd-analyze security` exposure (0 safest … 10).
const MAX_EXPOSURE: f64 = 2.5;
const SERVICES: [&str; 2] = ["amb-hil@.service", "amb-hil-controller@.service"];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Whether systemd-analyze runs; otherwise SKIPPED (or a failure under CI=true).
fn have_systemd_analyze(test: &str) -> bool {
    if Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        return true;
    }
    let why = format!(
        "{test}: systemd-analyze is missing (Debian package systemd; hil/setup installs it)"
    );
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{why}");
    eprintln!("SKIPPED: {why}");
    false
}

fn run(cmd: &mut Command) -> Output {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        o.status.success(),
        "{cmd:?}: {}\n{}{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A fresh install under a temporary prefix; removed (with the check that it goes) on drop.
struct Installed {
    top: PathBuf,
    prefix: PathBuf,
}

impl Installed {
    fn new(name: &str) -> Installed {
        let top = std::env::temp_dir().join(format!("amb-hil-units-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&top);
        let prefix = top.join("p");
        run(Command::new(root().join("hil/install"))
            .arg("--prefix")
            .arg(&prefix)
            .arg("--bin")
            .arg(BIN));
        Installed { top, prefix }
    }
    fn unit(&self, name: &str) -> PathBuf {
        self.prefix.join("lib/systemd/system").join(name)
    }
}

impl Drop for Installed {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.top);
    }
}

/// Lines of `out` that mention one of our files (other units of the host may have warnings
/// of their own that are not ours to fix).
fn complaints(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .chain(String::from_utf8_lossy(&out.stderr).lines())
        .filter(|l| l.contains("amb-hil"))
        .map(str::to_string)
        .collect()
}

#[test]
fn every_unit_verifies_clean() {
    if !have_systemd_analyze("every_unit_verifies_clean") {
        return;
    }
    let inst = Installed::new("verify");
    // The templates, and an instance of each (`%i` = rsm), as systemd loads them.
    let mut units: Vec<PathBuf> = SERVICES.iter().map(|s| inst.unit(s)).collect();
    for s in SERVICES {
        let instance = inst.unit(&s.replace("@.", "@rsm."));
        std::os::unix::fs::symlink(inst.unit(s), &instance).unwrap();
        units.push(instance);
    }
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .args(&units)
        .output()
        .unwrap();
    let c = complaints(&out);
    assert!(
        out.status.success() && c.is_empty(),
        "systemd-analyze verify: {}\n{}",
        out.status,
        c.join("\n")
    );
    eprintln!("systemd-analyze verify: clean for {} units", units.len());
}

/// The sources in `systemd/` name the default install paths that `hil/install` rewrites; a
/// path there that install does not rewrite would point at nothing on a bench PC.
#[test]
fn the_unit_sources_name_only_paths_install_rewrites() {
    for s in SERVICES {
        let text = std::fs::read_to_string(root().join("systemd").join(s)).unwrap();
        let exec = text
            .lines()
            .find(|l| l.starts_with("ExecStart="))
            .unwrap_or_else(|| panic!("{s}: no ExecStart"));
        assert!(
            exec.starts_with("ExecStart=/usr/local/bin/amb-hil "),
            "{s}: {exec}"
        );
        assert!(exec.contains("--rig /etc/amb-hil/%i.toml"), "{s}: {exec}");
    }
    assert!(
        std::fs::read_to_string(root().join("systemd/amb-hil@.service"))
            .unwrap()
            .contains("--http 127.0.0.1:8686"),
        "the service serves the live panel on loopback"
    );
    let emu = std::fs::read_to_string(root().join("systemd/amb-hil@.service")).unwrap();
    for must in [
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK",
        "CapabilityBoundingSet=CAP_SYS_NICE CAP_IPC_LOCK",
        "RestrictAddressFamilies=AF_CAN AF_UNIX AF_NETLINK AF_INET AF_INET6",
        "IPAddressDeny=any",
        "IPAddressAllow=localhost",
        "LimitMEMLOCK=infinity",
        "CPUSchedulingPolicy=fifo",
        "NoNewPrivileges=yes",
        "ProtectSystem=strict",
    ] {
        assert!(
            emu.lines().any(|l| l.starts_with(must)),
            "amb-hil@.service lacks {must}"
        );
    }
}

/// Parses "→ Overall exposure level for NAME: 1.4 OK".
fn exposure(out: &str) -> Option<f64> {
    let line = out.lines().find(|l| l.contains("Overall exposure level"))?;
    line.rsplit(':')
        .next()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[test]
fn the_services_expose_at_most_2_5() {
    if !have_systemd_analyze("the_services_expose_at_most_2_5") {
        return;
    }
    let inst = Installed::new("security");
    for s in SERVICES {
        let o = run(Command::new("systemd-analyze")
            .args(["security", "--offline=true", "--no-pager"])
            .arg(inst.unit(s)));
        let text = String::from_utf8_lossy(&o.stdout);
        let e = exposure(&text).unwrap_or_else(|| panic!("no exposure figure for {s}:\n{text}"));
        eprintln!("systemd-analyze security --offline=true {s}: exposure {e:.1}");
        assert!(
            e <= MAX_EXPOSURE,
            "{s}: exposure {e} > {MAX_EXPOSURE}:\n{text}"
        );
    }
    assert_eq!(
        exposure("→ Overall exposure level for x.service: 1.4 OK 🙂"),
        Some(1.4)
    );
}

/// `Section.Key` of every setting in a systemd INI file (comments and blanks skipped).
fn keys(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut section = String::new();
    let mut out = Vec::new();
    for l in text.lines().map(str::trim) {
        if l.is_empty() || l.starts_with('#') || l.starts_with(';') {
            continue;
        }
        if let Some(s) = l.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            section = s.to_string();
        } else {
            let (k, _) = l
                .split_once('=')
                .unwrap_or_else(|| panic!("{}: not KEY=VALUE: {l}", path.display()));
            assert!(
                !section.is_empty(),
                "{}: {l} outside a section",
                path.display()
            );
            out.push(format!("{section}.{}", k.trim()));
        }
    }
    out
}

/// The configuration parser of a systemd daemon holds every `Section.Key` it accepts as a
/// string (its gperf table): a key of ours missing from it is one this systemd ignores.
fn known_by(binary: &Path, key: &str) -> bool {
    let bytes = std::fs::read(binary).unwrap();
    bytes
        .windows(key.len() + 1)
        .any(|w| w.starts_with(key.as_bytes()) && !w[key.len()].is_ascii_alphanumeric())
}

#[test]
fn the_networkd_files_use_keys_this_systemd_knows() {
    let dir = root().join("systemd/network");
    let networkd = [
        "/lib/systemd/systemd-networkd",
        "/usr/lib/systemd/systemd-networkd",
    ]
    .iter()
    .map(Path::new)
    .find(|p| p.exists());
    let udevadm = ["/bin/udevadm", "/usr/bin/udevadm", "/sbin/udevadm"]
        .iter()
        .map(Path::new)
        .find(|p| p.exists());
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    let mut checked = 0;
    for f in &files {
        let ext = f.extension().and_then(|e| e.to_str()).unwrap_or("");
        let parser = match ext {
            "netdev" | "network" => networkd,
            "link" => udevadm,
            _ => panic!("{}: not a networkd or link file", f.display()),
        };
        let ks = keys(f);
        assert!(!ks.is_empty(), "{}: empty", f.display());
        let Some(parser) = parser else {
            let why = format!(
                "{}: no {} here to check its keys against",
                f.display(),
                if ext == "link" {
                    "udevadm"
                } else {
                    "systemd-networkd"
                }
            );
            eprintln!("SKIPPED (keys not checked): {why}");
            continue;
        };
        for k in ks {
            assert!(
                known_by(parser, &k),
                "{}: {k} is not a key {} knows",
                f.display(),
                parser.display()
            );
            checked += 1;
        }
    }
    eprintln!("networkd keys checked against this systemd: {checked}");
    let vcan = std::fs::read_to_string(dir.join("80-vcan0.netdev")).unwrap();
    assert!(vcan.contains("Kind=vcan") && vcan.contains("MTUBytes=72"));
    let can0 = std::fs::read_to_string(dir.join("80-can0.network")).unwrap();
    for k in ["BitRate=", "DataBitRate=", "FDMode=yes", "RestartSec="] {
        assert!(can0.contains(k), "80-can0.network lacks {k}");
    }
    let link = std::fs::read_to_string(dir.join("80-can0.link")).unwrap();
    assert!(link.contains("TransmitQueueLength=1000"));
}

#[test]
fn install_and_uninstall_into_a_temporary_prefix() {
    let inst = Installed::new("install");
    let p = &inst.prefix;
    for f in [
        "bin/amb-hil",
        "lib/systemd/system/amb-hil@.service",
        "lib/systemd/system/amb-hil-controller@.service",
        "lib/sysusers.d/amb-hil.conf",
        "share/amb-hil/dbc/amb-hil-fd.dbc",
        "share/amb-hil/network/80-vcan0.netdev",
        "share/amb-hil/scenarios/constant-10hz.toml",
        "etc/amb-hil/rsm.toml",
        "var/log/amb-hil",
    ] {
        assert!(p.join(f).exists(), "{f} not installed");
    }
    let unit = std::fs::read_to_string(inst.unit("amb-hil@.service")).unwrap();
    let exec = format!(
        "ExecStart={}/bin/amb-hil run --rig {}/etc/amb-hil/%i.toml",
        p.display(),
        p.display()
    );
    assert!(unit.contains(&exec), "install paths in the unit:\n{unit}");
    // The installed rig finds its installed DBC.
    let rig = p.join("etc/amb-hil/rsm.toml");
    run(Command::new(p.join("bin/amb-hil"))
        .arg("check")
        .arg("--rig")
        .arg(&rig));
    // From a folder that is not a clone, a scenario name is found among the installed ones.
    let out = inst.top.join("free-decay");
    run(Command::new(p.join("bin/amb-hil"))
        .current_dir(&inst.top)
        .args(["simulate", "-q", "--scenario", "free-decay-mode3", "--rig"])
        .arg(&rig)
        .arg("--out")
        .arg(&out));
    assert!(out.join("summary.json").exists());
    // The FMU's library, built beside the binary, is installed, and the installed binary
    // finds it without --library.
    if Path::new(BIN).with_file_name("libamb_fmu.so").exists() {
        assert!(p.join("lib/amb-hil/libamb_fmu.so").exists());
        let fmu = inst.top.join("rsm.fmu");
        run(Command::new(p.join("bin/amb-hil"))
            .args(["fmu", "--rig"])
            .arg(&rig)
            .arg("--out")
            .arg(&fmu));
        assert!(fmu.exists());
    }
    // An edited rig survives a reinstall, and --force replaces it.
    let edited = std::fs::read_to_string(&rig).unwrap() + "\n# edited on the bench\n";
    std::fs::write(&rig, &edited).unwrap();
    run(Command::new(root().join("hil/install"))
        .arg("--prefix")
        .arg(p)
        .arg("--bin")
        .arg(BIN));
    assert_eq!(std::fs::read_to_string(&rig).unwrap(), edited);
    run(Command::new(root().join("hil/install"))
        .arg("--prefix")
        .arg(p)
        .args(["--bin", BIN, "--force"]));
    assert!(!std::fs::read_to_string(&rig)
        .unwrap()
        .contains("edited on the bench"));
    // Uninstall keeps configuration and logs; --purge removes them.
    std::fs::write(p.join("var/log/amb-hil/keep.txt"), "log").unwrap();
    run(Command::new(root().join("hil/uninstall"))
        .arg("--prefix")
        .arg(p));
    assert!(!p.join("bin/amb-hil").exists());
    assert!(!p.join("lib").exists(), "emptied folders removed");
    assert!(rig.exists() && p.join("var/log/amb-hil/keep.txt").exists());
    run(Command::new(root().join("hil/install"))
        .arg("--prefix")
        .arg(p)
        .arg("--bin")
        .arg(BIN));
    run(Command::new(root().join("hil/uninstall"))
        .arg("--prefix")
        .arg(p)
        .arg("--purge"));
    let left: Vec<_> =
        std::fs::read_dir(p).map_or(Vec::new(), |d| d.map(|e| e.unwrap().path()).collect());
    assert!(left.is_empty(), "left after --purge: {left:?}");
}
