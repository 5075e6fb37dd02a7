//! Safety evidence at scale, through the `recell` binary: a sweep split
//! into shards and merged gives the summary of one run to the bit (base,
//! arm and whole-cell sweeps, with faults and behaviours), `merge` refuses
//! incomplete or mixed shards, and the cross-entropy search finds a case at
//! least as bad as ten times as many random samples, whose file replays it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn recell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recell")).args(args).output().expect("recell runs")
}

fn ok_json(args: &[&str]) -> Value {
    let out = recell(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("recell-campaign-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The summary without what depends on how and where it ran.
fn summary(mut doc: Value) -> String {
    for k in ["wall_s", "runs_per_s", "shard", "result", "files"] {
        doc.as_object_mut().unwrap().remove(k);
    }
    serde_json::to_string(&doc).unwrap()
}

/// Runs `sweep` whole and as four shards, merges the shards, and checks
/// that both summaries are the same text (every number to the bit).
fn whole_equals_merged(name: &str, sweep: &[&str]) -> Value {
    let d = dir(name);
    let whole = d.join("whole.json");
    let mut args = vec!["sweep"];
    args.extend(sweep);
    args.extend(["--json", "--result", s(&whole)]);
    let one = ok_json(&args);
    let mut files = Vec::new();
    for k in 1..=4 {
        let f = d.join(format!("shard{k}.json"));
        let shard = format!("{k}/4");
        let mut a = vec!["sweep"];
        a.extend(sweep);
        a.extend(["--json", "--shard", &shard, "--result", s(&f)]);
        ok_json(&a);
        files.push(f);
    }
    let mut m = vec!["sweep", "merge", "--json"];
    // Shards in any order.
    m.extend(files.iter().rev().map(|f| s(f)));
    let merged = ok_json(&m);
    assert_eq!(summary(one.clone()), summary(merged), "{name}");
    // An incomplete set is refused, naming the missing samples.
    let out = recell(&["sweep", "merge", s(&files[0]), s(&files[2])]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("samples are in no file"), "{err}");
    std::fs::remove_dir_all(&d).ok();
    one
}

#[test]
fn base_sweep_shards_merge_into_the_whole_sweep() {
    let doc = whole_equals_merged(
        "base",
        &["tiago-person-1", "--samples", "203", "--seed", "9", "--vary", "people.0.walk.speed_m_s=0.4..1.2"],
    );
    assert_eq!(doc["samples"], 203);
}

#[test]
fn arm_fault_campaign_shards_merge_into_the_whole_campaign() {
    let doc = whole_equals_merged(
        "arm",
        &[
            "franka-exp-4",
            "--samples",
            "5",
            "--seed",
            "2",
            "--vary",
            "operator.start_s=4..8",
            "--vary",
            "fault.dropout_at_s=5..9",
            "--vary",
            "fault.dropout_s=0.2..1.0",
        ],
    );
    assert_eq!(doc["contact"]["runs"], 5);
    // Each dropout of the operator stream shows as a stop for stale data
    // or the run kept its distance otherwise; every stop has a cause.
    let causes = doc["stops_by_cause"].as_object().unwrap();
    assert!(
        causes.keys().all(|k| ["separation", "stale_operator", "non_finite", "joint_limit"].contains(&k.as_str())),
        "{causes:?}"
    );
    assert_eq!(causes.values().map(|v| v.as_u64().unwrap()).sum::<u64>(), doc["protective_stops"].as_u64().unwrap());
}

#[test]
fn cell_campaign_shards_merge_into_the_whole_campaign() {
    let doc = whole_equals_merged(
        "cell",
        &[
            "cell",
            "--set",
            "tasks=3",
            "--samples",
            "4",
            "--seed",
            "1",
            "--vary",
            "skeleton_dropout_at_s=20..200",
            "--vary",
            "skeleton_dropout_s=0..3",
            "--vary",
            "intrude_at_s=50..300",
            "--vary",
            "intrude_s=5..20",
        ],
    );
    let arm = &doc["without_gaze"];
    assert_eq!(arm["runs"], 4);
    assert!(arm["cell_time_h"].as_f64().unwrap() > 4.0 * 400.0 / 3600.0, "{arm}");
    let with: Vec<&Value> = doc["samples"].as_array().unwrap().iter().collect();
    assert!(with.iter().all(|s| s["campaign"].as_object().unwrap().len() == 4));
    // The same draws without the faults and behaviours (the classic values
    // come first in each sample's stream): the intruding operator comes
    // closer to the robot in every run.
    let plain = ok_json(&["sweep", "cell", "--set", "tasks=3", "--samples", "4", "--seed", "1", "--json"]);
    for (a, b) in with.iter().zip(plain["samples"].as_array().unwrap()) {
        assert_eq!(a["operator_work_scale"], b["operator_work_scale"]);
        let (near, far) = (a["min_separation_m"].as_f64().unwrap(), b["min_separation_m"].as_f64().unwrap());
        assert!(near < far - 0.05, "with the intrusion {near} m, without {far} m");
    }
}

#[test]
fn the_search_beats_ten_times_the_random_samples_and_its_file_replays_it() {
    let d = dir("falsify");
    let doc = ok_json(&[
        "falsify",
        "tiago-person-1",
        "--vary",
        "people.0.walk.speed_m_s=0.4..1.4",
        "--vary",
        "people.0.walk.start.1=-0.5..0.5",
        "--vary",
        "people.0.walk.heading_deg=150..210",
        "--vary",
        "sensors.people.latency_s=0..0.3",
        "--refine",
        "0.3",
        "--budget",
        "40",
        "--batch",
        "10",
        "--compare-random",
        "400",
        "--seed",
        "1",
        "--json",
        "--out",
        s(&d),
    ]);
    let worst = doc["worst"]["score_m"].as_f64().unwrap();
    let random = doc["random"]["worst"]["score_m"].as_f64().unwrap();
    assert_eq!(doc["random"]["runs"], 400);
    assert!(worst <= random, "search {worst} vs random {random}");
    assert_eq!(doc["search_at_least_as_bad"], true);
    // The written scenario replays the worst case with its seed.
    let file = d.join("tiago-person-1_worst.toml");
    let seed = doc["worst"]["seed"].as_u64().unwrap().to_string();
    let replay = ok_json(&["sim", s(&file), "--seed", &seed, "--json"]);
    assert_eq!(replay["min_clearance_m"].as_f64().unwrap(), worst);
    // And its recording: the same run, tick by tick.
    assert_eq!(doc["worst_replayed_m"].as_f64().unwrap(), worst);
    let recorded = recorded_topics(&d.join("tiago-person-1_worst.mcap"));
    for topic in ["/tf", "/sim/scene", "/sim/sample", "/sim/metrics"] {
        assert!(recorded.iter().any(|(t, _)| t == topic), "{topic}: {recorded:?}");
    }
    let metrics = &recorded.iter().find(|(t, _)| t == "/sim/metrics").unwrap().1;
    assert_eq!(metrics["min_clearance_m"].as_f64().unwrap(), worst);
    std::fs::remove_dir_all(&d).ok();
}

/// The topics of a recording's messages, with each topic's last message.
fn recorded_topics(path: &Path) -> Vec<(String, Value)> {
    let mut topics: Vec<(String, Value)> = Vec::new();
    for m in recell_io::recording::read_recording(path).expect("the recording reads") {
        match topics.iter_mut().find(|(t, _)| *t == m.topic) {
            Some(entry) => entry.1 = m.value,
            None => topics.push((m.topic, m.value)),
        }
    }
    topics
}

#[test]
fn the_refined_search_beats_ten_times_the_random_samples_on_the_reaching_operator_where_cem_alone_did_not() {
    let d = dir("falsify-arm");
    let vary = [
        "operator.start_s=2..14",
        "operator.extend_s=0.3..1.5",
        "operator.target_m.0=0.5..0.8",
        "operator.target_m.1=-0.35..0.05",
        "fault.dropout_at_s=0..20",
        "fault.dropout_s=0..1.5",
        "fault.latency_s=0..0.15",
    ];
    let args = |extra: &[&str]| -> Vec<String> {
        // The search without the Latin hypercube and the bound probes: the
        // refinement against CEM alone (with them, the 10 runs of seed 1
        // find no contact, 0.091 m; docs/safety-evidence.md).
        let mut a: Vec<String> = [
            "falsify",
            "franka-exp-4",
            "--budget",
            "10",
            "--batch",
            "5",
            "--seed",
            "1",
            "--json",
            "--first-batch",
            "uniform",
            "--bound-probes",
            "0",
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        for v in vary {
            a.extend(["--vary".to_string(), v.to_string()]);
        }
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        ok_json(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let doc = run(&["--compare-random", "100", "--out", s(&d)]);
    assert_eq!(doc["noise"], "common");
    assert_eq!(doc["random"]["runs"], 100);
    let worst = doc["worst"]["score_m"].as_f64().unwrap();
    let random = doc["random"]["worst"]["score_m"].as_f64().unwrap();
    assert!(worst <= random && worst < 0.0, "search {worst} vs random {random}");
    assert_eq!(doc["search_at_least_as_bad"], true);
    // The cross-entropy method alone, each run with its own noise, on the
    // same budget and seed: a milder worst case than the random samples'.
    let cem = run(&["--refine", "0", "--noise", "per-run"]);
    let cem_worst = cem["worst"]["score_m"].as_f64().unwrap();
    assert!(cem_worst > random, "CEM alone {cem_worst} vs random {random}");
    // The written scenario replays the worst case with its seed.
    let file = d.join("franka-exp-4_worst.toml");
    let seed = doc["worst"]["seed"].as_u64().unwrap().to_string();
    let replay = ok_json(&["sim", s(&file), "--seed", &seed, "--json"]);
    assert_eq!(replay["min_distance_m"].as_f64().unwrap(), worst);
    assert_eq!(replay["contact"], true);
    // And its recording: the robot's spheres and the operator's capsules.
    assert_eq!(doc["worst_replayed_m"].as_f64().unwrap(), worst);
    let recorded = recorded_topics(&d.join("franka-exp-4_worst.mcap"));
    let scene = &recorded.iter().find(|(t, _)| t == "/sim/scene").expect("a scene").1;
    let entities = scene["entities"].as_array().unwrap();
    assert!(entities[0]["spheres"].as_array().unwrap().len() > 10, "{scene}");
    assert!(!entities[1]["lines"].as_array().unwrap().is_empty(), "the operator's capsules");
    let metrics = &recorded.iter().find(|(t, _)| t == "/sim/metrics").unwrap().1;
    assert_eq!(metrics["min_distance_m"].as_f64().unwrap(), worst, "a contact scores its separation");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn the_robot_approaching_objective_scores_the_cell_by_its_own_metric_and_the_file_replays_it() {
    let d = dir("falsify-approach");
    let vary = ["--vary", "intrude_at_s=20..200", "--vary", "intrude_s=0..15", "--vary", "reach_at_s=20..200"];
    let mut args = vec!["falsify", "cell", "--set", "tasks=6", "--objective", "robot-approaching"];
    args.extend(vary);
    args.extend(["--budget", "4", "--batch", "2", "--compare-random", "2", "--seed", "1", "--threads", "1"]);
    args.extend(["--json", "--out", s(&d)]);
    let doc = ok_json(&args);
    assert_eq!(doc["objective"], "robot-approaching");
    let worst = doc["worst"]["score_m"].as_f64().unwrap();
    let runs: Vec<f64> = doc["runs"].as_array().unwrap().iter().map(|r| r["score_m"].as_f64().unwrap()).collect();
    assert_eq!(runs.len(), 4);
    // The reported worst case is at least as low as every run the search evaluated.
    assert!(runs.iter().all(|r| worst <= *r), "worst {worst}, runs {runs:?}");
    assert!(runs.contains(&worst));
    // The recorded replay of the written case scores the same.
    assert_eq!(doc["worst_replayed_m"].as_f64().unwrap(), worst);
    let case: Value = serde_json::from_str(&std::fs::read_to_string(d.join("cell_worst.json")).unwrap()).unwrap();
    assert_eq!(case["options"]["approach_metric"], true);
    assert!(d.join("cell_worst/run/run_0.mcap").exists());
    // The random baseline runs the sweep's samples, scored by the same
    // metric: never below their smallest separation.
    let mut sweep = vec!["sweep", "cell", "--set", "tasks=6"];
    sweep.extend(vary);
    sweep.extend(["--samples", "2", "--seed", "1", "--json"]);
    let samples = ok_json(&sweep)["samples"].as_array().unwrap().clone();
    let rw = &doc["random"]["worst"];
    let sample = &samples[doc["random"]["worst_index"].as_u64().unwrap() as usize];
    assert_eq!(sample["seed"], rw["seed"], "the baseline's worst is that sample of the sweep");
    assert!(sample.get("min_separation_robot_approaching_m").is_none(), "the sweep does not measure it");
    assert!(rw["score_m"].as_f64().unwrap() >= sample["min_separation_m"].as_f64().unwrap(), "{rw} {sample}");
    // Only the cell measures it.
    let out = recell(&[
        "falsify",
        "tiago-person-1",
        "--objective",
        "robot-approaching",
        "--vary",
        "sensors.people.latency_s=0..0.3",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::remove_dir_all(&d).ok();
}

/// The row of sample `i` in a result file.
fn row(result: &Path, i: usize) -> Value {
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(result).unwrap()).unwrap();
    doc["rows"].as_array().unwrap().iter().find(|r| r["index"] == i).expect("the sample's row")["outcome"].clone()
}

/// Runs `recell sweep` with the sweep's arguments and `extra`.
fn sweep(sweep: &[&str], extra: &[&str]) -> Value {
    let mut args = vec!["sweep"];
    args.extend(sweep);
    args.extend(extra);
    ok_json(&args)
}

/// The seed in the `# Replay: recell sim FILE --seed S` line of a case file.
fn replay_seed(file: &Path) -> String {
    let text = std::fs::read_to_string(file).unwrap();
    let line = text.lines().find(|l| l.starts_with("# Replay: recell sim ")).expect("a replay line");
    line.rsplit(' ').next().unwrap().to_owned()
}

#[test]
fn case_of_writes_the_file_that_replays_one_sample_of_a_sweep() {
    let d = dir("case-of");
    // A base sweep: the scenario with the sample's values, run with its seed.
    let base = ["tiago-person-1", "--samples", "6", "--seed", "9", "--vary", "people.0.walk.speed_m_s=0.4..1.2"];
    let result = d.join("base.json");
    sweep(&base, &["--json", "--result", s(&result)]);
    let written = sweep(&base, &["--case-of", "4", "--out", s(&d), "--json"]);
    let file = d.join("tiago-person-1_sample-4.toml");
    assert_eq!(written["file"], s(&file));
    let sample = row(&result, 4);
    assert_eq!(written["seed"], sample["seed"]);
    let replay = ok_json(&["sim", s(&file), "--seed", &replay_seed(&file), "--json"]);
    assert_eq!(replay["min_clearance_m"], sample["min_clearance_m"]);
    // An arm campaign.
    let arm = ["franka-exp-4", "--samples", "3", "--seed", "2", "--vary", "operator.start_s=4..8"];
    let result = d.join("arm.json");
    sweep(&arm, &["--json", "--result", s(&result)]);
    sweep(&arm, &["--case-of", "2", "--out", s(&d), "--json"]);
    let file = d.join("franka-exp-4_sample-2.toml");
    let replay = ok_json(&["sim", s(&file), "--seed", &replay_seed(&file), "--json"]);
    assert_eq!(replay["min_distance_m"], row(&result, 2)["min_separation_m"]);
    // The whole cell: a case file for `recell demo --cell-only --case`.
    let cell = [
        "cell",
        "--set",
        "tasks=3",
        "--samples",
        "3",
        "--seed",
        "1",
        "--vary",
        "intrude_at_s=50..300",
        "--vary",
        "intrude_s=5..20",
    ];
    let result = d.join("cell.json");
    sweep(&cell, &["--json", "--result", s(&result)]);
    sweep(&cell, &["--case-of", "1", "--out", s(&d), "--json"]);
    let file = d.join("cell_sample-1.json");
    let case: Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(case["tasks"], 3);
    assert_eq!(case["options"]["behaviours"]["intrusions"].as_array().unwrap().len(), 1);
    let run_dir = d.join("cell-replay");
    let replay = ok_json(&["demo", "--cell-only", "--case", s(&file), "--out", s(&run_dir), "--json"]);
    let sample = row(&result, 1);
    assert_eq!(replay["min_separation_m"], sample["min_separation_m"]);
    assert_eq!(replay["executed_makespan_s"], sample["executed_makespan_s"]);
    // A sample the sweep does not have is refused.
    let out = recell(&["sweep", "cell", "--set", "tasks=3", "--samples", "3", "--case-of", "3"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--case-of 3"), "{err}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_cell_sweep_charts_the_separation_by_each_varied_key() {
    let d = dir("by-key");
    let doc = ok_json(&[
        "sweep",
        "cell",
        "--set",
        "tasks=3",
        "--samples",
        "4",
        "--seed",
        "1",
        "--vary",
        "intrude_at_s=50..300",
        "--vary",
        "marker_loss_s=2..2",
        "--json",
        "--out",
        s(&d),
    ]);
    let files: Vec<&str> = doc["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    let by: Vec<&str> =
        files.iter().filter_map(|f| f.rsplit('/').next()?.strip_prefix("cell_separation_by_")).collect();
    // The classic four (varied by default) and the one campaign key with a
    // range; not the key held at one value.
    assert_eq!(
        by,
        [
            "operator_work_scale.svg",
            "operator_speed_scale.svg",
            "skeleton_noise_m.svg",
            "skeleton_extra_latency_s.svg",
            "intrude_at_s.svg"
        ]
    );
    let svg = std::fs::read_to_string(d.join("cell_separation_by_intrude_at_s.svg")).unwrap();
    for label in ["minimum", "10 % quantile", "median", "4 runs"] {
        assert!(svg.contains(label), "{label}");
    }
    std::fs::remove_dir_all(&d).ok();
}
