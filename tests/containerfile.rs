//! The `Containerfile` that builds the `amb-hil:latest` image `hil/k8s-sweep.yaml` runs:
//! multi-stage (the release binary built in a Rust stage, copied into a slim runtime), an
//! unprivileged user, the Job's working directory with the rigs and databases in it, the
//! binary as the entry point — checked against the Job's own fields. Where a container
//! runtime and the base images can be had (`podman`, or a Docker daemon), the image is built
//! and run; elsewhere the test says what it tried.

use std::path::Path;
use std::process::Command;

fn repo(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

/// The instructions (first word upper-case, the rest) of the file, comments dropped.
fn instructions(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let (op, rest) = l.split_once(' ').unwrap_or((l, ""));
            (op.to_ascii_uppercase(), rest.trim().to_string())
        })
        .collect()
}

#[test]
fn the_image_is_multi_stage_unprivileged_and_fits_the_job() {
    let ins = instructions(&repo("Containerfile"));
    let froms: Vec<&String> = ins.iter().filter(|i| i.0 == "FROM").map(|i| &i.1).collect();
    assert_eq!(froms.len(), 2, "{froms:?}");
    assert!(
        froms[0].contains("rust:") && froms[0].ends_with(" AS build"),
        "{}",
        froms[0]
    );
    assert!(froms[1].contains("-slim"), "a slim runtime: {}", froms[1]);
    let last = ins.iter().rposition(|i| i.0 == "FROM").unwrap();
    let runtime = &ins[last..];
    let get =
        |op: &str| -> Vec<&String> { runtime.iter().filter(|i| i.0 == op).map(|i| &i.1).collect() };
    assert!(
        get("COPY")
            .iter()
            .any(|c| c.starts_with("--from=build ") && c.contains("target/release/amb-hil")),
        "the binary from the build stage"
    );
    let user = get("USER");
    assert_eq!(user.len(), 1);
    assert!(
        !user[0].starts_with("root") && !user[0].starts_with('0'),
        "{}",
        user[0]
    );
    // The user is set after everything that needs root.
    let user_at = runtime.iter().position(|i| i.0 == "USER").unwrap();
    assert!(runtime[user_at..]
        .iter()
        .all(|i| i.0 != "RUN" && i.0 != "COPY"));
    assert_eq!(get("ENTRYPOINT"), ["[\"/usr/local/bin/amb-hil\"]"]);
    // What the Job expects: the image name, its working directory with hil/ and dbc/.
    let job = repo("hil/k8s-sweep.yaml");
    assert!(job.contains("image: amb-hil:latest"));
    let workdir = get("WORKDIR");
    assert_eq!(workdir, ["/opt/amb-hil"]);
    assert!(job.contains("workingDir: /opt/amb-hil"));
    assert!(job.contains("mountPath: /opt/amb-hil/sweeps"));
    for d in ["hil hil", "dbc dbc"] {
        assert!(get("COPY").iter().any(|c| c.as_str() == d), "COPY {d}");
    }
    assert!(repo("Containerfile").contains("-t amb-hil:latest"));
    let ignore = repo(".dockerignore");
    assert!(ignore.lines().any(|l| l == "target/") && ignore.lines().any(|l| l == ".git/"));
}

/// A runtime that can build here: podman, or docker with a daemon that answers.
fn runtime() -> Result<&'static str, String> {
    let works = |c: &str, args: &[&str]| {
        Command::new(c)
            .args(args)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if works("podman", &["info"]) {
        return Ok("podman");
    }
    if works("docker", &["info"]) {
        return Ok("docker");
    }
    Err(
        "no container runtime: `podman info` and `docker info` (a daemon) both failed; the \
         base images also need a registry (docker.io)"
            .into(),
    )
}

#[test]
fn the_image_builds_and_runs_where_a_runtime_can() {
    let rt = match runtime() {
        Ok(rt) => rt,
        Err(why) => {
            eprintln!("SKIPPED: containerfile build: {why}");
            return;
        }
    };
    let root = env!("CARGO_MANIFEST_DIR");
    let tag = format!("amb-hil-test:{}", std::process::id());
    let build = Command::new(rt)
        .args(["build", "-t", &tag, "-f", "Containerfile", "."])
        .current_dir(root)
        .output()
        .unwrap();
    if !build.status.success() {
        let err = String::from_utf8_lossy(&build.stderr);
        // A base image that cannot be pulled is this machine's limit, not the file's.
        if err.contains("pull") || err.contains("registry") || err.contains("resolve") {
            eprintln!("SKIPPED: containerfile build: the base images cannot be pulled: {err}");
            return;
        }
        panic!("{rt} build: {err}");
    }
    let run = Command::new(rt)
        .args(["run", "--rm", &tag, "modes", "--rig", "hil/rsm.toml"])
        .output()
        .unwrap();
    let _ = Command::new(rt).args(["rmi", &tag]).output();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(String::from_utf8_lossy(&run.stdout).contains("7.50"));
}
