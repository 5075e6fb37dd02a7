//! The saccade-reset filter against the 5-sample mean on the OpenFace-like
//! sessions with blinks (issue 18, part 3): its lag as a fraction of the
//! mean's at or under the mean's jitter, on the 32 judged sessions (seeds
//! 1–32; its settings were chosen on seeds 101–132), and the fixations the
//! arm reaches with it on the bundled sessions.

use recell_gaze::eval::{
    COMPARISON_SEEDS, ComparisonCase, RunConfig, compare, comparison_cases, filter_quality, synthetic_sessions,
    tuned_saccade_reset,
};
use recell_gaze::{FilterSpec, FixationConfig, GazeFollower};

fn chain() -> recell_kin::Chain {
    recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool())
}

/// Sessions the verdicts are judged on, disjoint from the tuning seeds.
const JUDGED_SEEDS: std::ops::Range<u64> = 1..33;

/// (lag, jitter) of the case's saccade-reset setting as fractions of
/// mean:5's, means over the judged sessions (filter alone: the numbers of
/// a full run).
fn against_mean5(case: &ComparisonCase) -> (f64, f64) {
    let follower = GazeFollower::new(chain(), case.run.follower).unwrap();
    let sessions = synthetic_sessions(&case.synth, JUDGED_SEEDS).unwrap();
    let n = sessions.len() as f64;
    let tuned = tuned_saccade_reset(case.name).unwrap();
    let q: Vec<(f64, f64)> = [FilterSpec::Mean { window: 5 }, tuned]
        .iter()
        .map(|&filter| {
            let run = RunConfig { filter, ..case.run };
            sessions.iter().fold((0.0, 0.0), |(lag, jitter), (script, samples)| {
                let q = filter_quality(samples, script, &run, &follower).unwrap();
                (lag + q.lag_s.unwrap() / n, jitter + q.jitter_rest_m.unwrap() / n)
            })
        })
        .collect();
    let ratios = (q[1].0 / q[0].0, q[1].1 / q[0].1);
    eprintln!(
        "{}: {tuned}: lag ×{:.4}, jitter ×{:.4} (mean:5 {:.3} s, {:.1} mm)",
        case.name,
        ratios.0,
        ratios.1,
        q[0].0,
        q[0].1 * 1e3
    );
    ratios
}

#[test]
fn at_openface_rate_it_has_a_third_of_the_mean_lag_at_its_jitter() {
    let (lag, jitter) = against_mean5(&comparison_cases()[2]);
    assert!(lag <= 1.0 / 3.0 && jitter <= 1.0, "lag ×{lag:.3}, jitter ×{jitter:.3}");
}

#[test]
fn at_the_loop_rate_it_has_a_third_of_the_mean_lag_at_its_jitter() {
    let (lag, jitter) = against_mean5(&comparison_cases()[0]);
    assert!(lag <= 1.0 / 3.0 && jitter <= 1.0, "lag ×{lag:.3}, jitter ×{jitter:.3}");
}

#[test]
fn fixations_reached_with_the_saccade_reset_filter() {
    // The bundled sessions (seeds 1–8, 96 fixations per case), blinks
    // included: at least 95 of 96 at 2–3 Hz and at 20–30 Hz with the arm
    // following the filter's every output (the filter's estimate is
    // already a fixation's mean). With the fixation classifier on top as
    // well, the 2–3 Hz loop reaches 94: the classifier's new fixation
    // waits for a second sample 0.3–0.5 s later and 0.15 s of span.
    let cases = comparison_cases();
    for case in [&cases[0], &cases[2]] {
        let filter = tuned_saccade_reset(case.name).unwrap();
        let mut reached = Vec::new();
        for fixations in [None, Some(FixationConfig::default())] {
            let run = RunConfig { fixations, ..case.run };
            let row = compare(&chain(), &case.synth, &run, &[filter], COMPARISON_SEEDS).unwrap().remove(0);
            assert_eq!(row.fixations, 96);
            reached.push(row.fixations_reached);
        }
        eprintln!("{}: {filter}: every sample {}/96, fixations {}/96", case.name, reached[0], reached[1]);
        assert!(reached[0] >= 95, "{}: {reached:?}", case.name);
        assert!(reached[1] >= 94, "{}: {reached:?}", case.name);
    }
}
