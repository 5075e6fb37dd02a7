//! The fuzzer's short pass that CI runs: about ten seconds over every
//! parser, no case may panic. Every crash the fuzzer ever found is kept as a
//! regression case in `tests/data/crashes` and replayed here first.

use std::time::Duration;

use recell_fuzz::{Budget, all, fuzz, run_one};

#[test]
fn recorded_crashes_do_not_crash_any_more() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/crashes");
    let targets = all();
    let mut replayed = 0;
    for entry in std::fs::read_dir(&dir).expect("crash folder") {
        let path = entry.expect("entry").path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        let Some(t) = targets.iter().find(|t| name.starts_with(&format!("{}-", t.name))) else { continue };
        let input = std::fs::read(&path).expect("readable");
        if let Err(e) = run_one(t, &input) {
            panic!("{name}: {e}");
        }
        replayed += 1;
    }
    assert!(replayed > 0, "no recorded cases in {}", dir.display());
}

#[test]
fn ten_second_pass_over_every_parser_finds_no_crash() {
    let targets = all();
    let per_target = Duration::from_secs_f64(10.0 / targets.len() as f64);
    let mut total = 0;
    for t in &targets {
        let r = fuzz(
            t,
            &Budget { cases: u64::MAX, time: Some(per_target), per_case_limit: Duration::from_secs(10), seed: 7 },
        );
        assert!(
            r.crash_count == 0,
            "{}: {} crashes, first: {:?}",
            t.name,
            r.crash_count,
            r.crashes.first().map(|c| &c.message)
        );
        // The seeds run first and are accepted.
        assert!(
            r.cases >= t.seeds.len() as u64 && r.accepted >= 1,
            "{}: {} cases, {} accepted",
            t.name,
            r.cases,
            r.accepted
        );
        total += r.cases;
    }
    assert!(total > 100, "{total} cases in the pass");
}
