//! The sweep on a distributed engine: `tools/ray_sweep.py` sends the shards
//! of a sweep to a Ray cluster (a head and two worker nodes it starts on
//! 127.0.0.1, inside a network namespace with only loopback) as tasks that
//! run the `recell` binary, merges them, and gives what the same sweep run
//! locally gives, to the bit.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

const TEST: &str = "ray_cluster_sweep_equals_the_local_sweep";

fn without_run_details(mut doc: Value) -> String {
    for k in ["wall_s", "runs_per_s", "shard", "result", "files"] {
        doc.as_object_mut().unwrap().remove(k);
    }
    serde_json::to_string(&doc).unwrap()
}

#[test]
#[ignore = "needs the Python package ray and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn ray_cluster_sweep_equals_the_local_sweep() {
    if !recell_testkit::in_loopback_netns(TEST, "ray") {
        return;
    }
    let recell = env!("CARGO_BIN_EXE_recell");
    let sweep = [
        "sweep",
        "tiago-person-1",
        "--samples",
        "120",
        "--seed",
        "4",
        "--vary",
        "people.0.walk.speed_m_s=0.4..1.2",
        "--vary",
        "sensors.people.latency_s=0..0.2",
    ];
    let local = Command::new(recell).args(sweep).arg("--json").output().unwrap();
    assert!(local.status.success(), "{}", String::from_utf8_lossy(&local.stderr));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/ray_sweep.py");
    let work = std::env::temp_dir().join(format!("recell-ray-{}", std::process::id()));
    let ray = Command::new("python3")
        .arg(&script)
        .args(["--local-cluster", "2", "--shards", "4", "--json", "--recell", recell, "--work-dir"])
        .arg(&work)
        .arg("--")
        .args(sweep)
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&ray.stderr);
    assert!(ray.status.success(), "{err}");
    assert!(err.contains("4/4 shards"), "no progress shown: {err}");
    for k in 1..=4 {
        assert!(work.join(format!("shard-{k}-of-4.json")).is_file(), "shard {k} missing");
    }
    let local: Value = serde_json::from_slice(&local.stdout).unwrap();
    let merged: Value = serde_json::from_slice(&ray.stdout).unwrap();
    assert_eq!(merged["samples"], 120);
    assert_eq!(without_run_details(local), without_run_details(merged));
    std::fs::remove_dir_all(&work).ok();
    println!("{TEST} ok");
}
