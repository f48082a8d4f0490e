//! The cluster recipes for `amb-hil sweep`: `hil/k8s-sweep.yaml` parses as YAML (PyYAML from
//! the project venv) and is an Indexed Job whose pods, for JOB_COMPLETION_INDEX = 0 … N−1,
//! run shards 1/N … N/N exactly once each — the same `amb-hil sweep` command lines, shard for
//! shard, as the array tasks of `hil/slurm-sweep.sh` — and whose merge Job joins those
//! outputs. The command lines are those the shells really run: `amb-hil` is, for these two
//! tests only, a script on PATH that records its arguments. (`hil/slurm-test` runs the Slurm
//! script on a real Slurm cluster with the real binary.)

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The documents of `hil/k8s-sweep.yaml`, through `yaml.safe_load_all` and JSON.
fn k8s_documents(python: &Path) -> Vec<Value> {
    let out = Command::new(python)
        .args([
            "-c",
            "import json, sys, yaml\n\
             print(json.dumps(list(yaml.safe_load_all(open(sys.argv[1])))))",
        ])
        .arg(Path::new(ROOT).join("hil/k8s-sweep.yaml"))
        .output()
        .unwrap_or_else(|e| panic!("run {}: {e}", python.display()));
    assert!(
        out.status.success(),
        "hil/k8s-sweep.yaml does not parse: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let docs: Vec<Value> = serde_json::from_slice(&out.stdout).unwrap();
    docs.into_iter().filter(|d| !d.is_null()).collect()
}

/// A folder with an `amb-hil` that writes its arguments, one per line, to `$CAPTURE`.
fn capture_bin(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "amb-hil-sweep-cluster-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bin = dir.join("amb-hil");
    std::fs::write(&bin, "#!/bin/sh\nprintf '%s\\n' \"$@\" > \"$CAPTURE\"\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    dir
}

/// Runs `cmd` with the capturing `amb-hil` first on PATH; returns the arguments it got.
fn captured(mut cmd: Command, bin: &Path) -> Vec<String> {
    let file = bin.join("args");
    let _ = std::fs::remove_file(&file);
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for (k, _) in std::env::vars() {
        if k.starts_with("AMB_SWEEP_") || k.starts_with("SLURM_") {
            cmd.env_remove(k);
        }
    }
    let out = cmd
        .env("PATH", path)
        .env("CAPTURE", &file)
        .current_dir(ROOT)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(&file)
        .unwrap_or_else(|e| panic!("{cmd:?} did not run amb-hil: {e}"))
        .lines()
        .map(String::from)
        .collect()
}

/// The value after `flag` in an argument list.
fn flag<'a>(args: &'a [String], flag: &str) -> &'a str {
    let i = args
        .iter()
        .position(|a| a == flag)
        .unwrap_or_else(|| panic!("no {flag} in {args:?}"));
    &args[i + 1]
}

fn with_label<'a>(docs: &'a [Value], kind: &str, part: &str) -> Vec<&'a Value> {
    docs.iter()
        .filter(|d| d["kind"] == kind && d["metadata"]["labels"]["amb-hil/part"] == part)
        .collect()
}

#[test]
fn k8s_indexed_job_runs_the_slurm_sweep_shard_for_shard() {
    let Some(python) = common::tools::python_or_skip("sweep_cluster") else {
        return;
    };
    let docs = k8s_documents(&python);
    let jobs = with_label(&docs, "Job", "shards");
    assert_eq!(jobs.len(), 1, "one shard Job labelled amb-hil/part=shards");
    let job = jobs[0];
    assert_eq!(job["apiVersion"], "batch/v1");
    let spec = &job["spec"];
    assert_eq!(spec["completionMode"], "Indexed");
    let n = spec["completions"].as_u64().expect("completions") as usize;
    let parallelism = spec["parallelism"].as_u64().expect("parallelism") as usize;
    assert!(
        (1..=n).contains(&parallelism),
        "parallelism {parallelism} of {n} completions"
    );
    let pod = &spec["template"]["spec"];
    // Indexed Jobs need a restart policy of Never or OnFailure.
    assert!(["Never", "OnFailure"].contains(&pod["restartPolicy"].as_str().unwrap()));
    let container = &pod["containers"][0];
    assert_eq!(container["command"], serde_json::json!(["/bin/sh", "-c"]));
    let script = container["args"][0]
        .as_str()
        .expect("args[0]: the shell script");
    // The volume the shards write to is the claim of this file, mounted where --out points.
    let claim = &pod["volumes"][0]["persistentVolumeClaim"]["claimName"];
    let claims: Vec<&Value> = docs
        .iter()
        .filter(|d| d["kind"] == "PersistentVolumeClaim")
        .map(|d| &d["metadata"]["name"])
        .collect();
    assert_eq!(claims, vec![claim]);
    // Mounted on sweeps/ of the working directory: the shards' --out is the Slurm tasks'.
    let mount = container["volumeMounts"][0]["mountPath"].as_str().unwrap();
    let workdir = container["workingDir"].as_str().unwrap();
    assert_eq!(mount, format!("{workdir}/sweeps"));

    let bin = capture_bin("k8s");
    let mut shards = Vec::new();
    let mut outs = Vec::new();
    for index in 0..n {
        let mut sh = Command::new("/bin/sh");
        sh.args(["-c", script])
            .env("JOB_COMPLETION_INDEX", index.to_string());
        let k8s = captured(sh, &bin);
        // The Slurm array task of the same shard (task ids 1 … N).
        let mut task = Command::new("bash");
        task.arg("hil/slurm-sweep.sh")
            .env("SLURM_ARRAY_TASK_ID", (index + 1).to_string())
            .env("SLURM_CPUS_PER_TASK", "2");
        let slurm = captured(task, &bin);
        assert_eq!(k8s[0], "sweep", "{k8s:?}");
        let shard = flag(&k8s, "--shard").to_string();
        assert_eq!(shard, flag(&slurm, "--shard"), "index {index}");
        let out = flag(&k8s, "--out").to_string();
        assert!(out.starts_with("sweeps/"), "{out} is not on the volume");
        // The same command line, output folder included.
        assert_eq!(k8s, slurm, "index {index}");
        shards.push(shard);
        outs.push(out);
    }
    let mut expected: Vec<String> = (1..=n).map(|k| format!("{k}/{n}")).collect();
    assert_eq!(shards, expected, "JOB_COMPLETION_INDEX + 1 over 0 … {n}−1");
    shards.sort();
    expected.sort();
    assert_eq!(shards, expected);

    // The merge Job joins exactly those outputs, on the same claim.
    let merges = with_label(&docs, "Job", "merge");
    assert_eq!(merges.len(), 1, "one merge Job labelled amb-hil/part=merge");
    let mpod = &merges[0]["spec"]["template"]["spec"];
    assert_eq!(mpod["containers"][0]["workingDir"], workdir);
    assert_eq!(mpod["containers"][0]["volumeMounts"][0]["mountPath"], mount);
    let cmd: Vec<String> = mpod["containers"][0]["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(cmd[..3], ["amb-hil", "sweep", "merge"]);
    let i = cmd.iter().position(|a| a == "--out").unwrap();
    assert_eq!(cmd[3..i], outs[..]);
    assert_eq!(
        mpod["volumes"][0]["persistentVolumeClaim"]["claimName"],
        *claim
    );
    let _ = std::fs::remove_dir_all(&bin);
}

/// `hil/slurm-sweep.sh --local` runs the array's sweep whole: the same command line as a
/// task's without `--shard` and `--jobs`, into `…/whole` beside the shards.
#[test]
fn slurm_script_local_is_the_whole_sweep() {
    let bin = capture_bin("local");
    let mut local = Command::new("bash");
    local.args(["hil/slurm-sweep.sh", "--local"]);
    let whole = captured(local, &bin);
    let mut task = Command::new("bash");
    task.arg("hil/slurm-sweep.sh")
        .env("SLURM_ARRAY_TASK_ID", "1");
    let shard = captured(task, &bin);
    assert_eq!(flag(&whole, "--out"), "sweeps/damping/whole");
    assert_eq!(flag(&shard, "--out"), "sweeps/damping/shard-1");
    assert_eq!(flag(&shard, "--shard"), "1/4");
    let drop = |a: &[String], flags: &[&str]| -> Vec<String> {
        let mut v = Vec::new();
        let mut it = a.iter();
        while let Some(x) = it.next() {
            if flags.contains(&x.as_str()) {
                it.next();
            } else {
                v.push(x.clone());
            }
        }
        v
    };
    assert_eq!(
        drop(&whole, &["--out"]),
        drop(&shard, &["--out", "--shard", "--jobs"])
    );
    let _ = std::fs::remove_dir_all(&bin);
}
