//! Section 4.3.4 as a scenario: on the dissertation loop's sample rate (our
//! inference: 2–3 Hz) a longer moving mean is smoother but lags more (about
//! 1 s raw, 3 s with 5 samples, 4 s with 10, TCP behind the gaze), which
//! OpenFace's own 20–30 Hz cannot give; One Euro settings reach the
//! 5-sample mean's jitter with at most a third of its lag when the tracker
//! is steady, not with the OpenFace-like errors (frame error correlated
//! over frames, blinks pulling the gaze down), at either rate; and the
//! synthetic OpenFace has the ~9° per-eye error of 4.1.2 as a session bias.

use recell_gaze::eval::{
    COMPARISON_SEEDS, ComparisonCase, ComparisonRow, RunConfig, compare, comparison_cases, comparison_filters,
    filter_quality, synthetic_sessions, tuned_one_euro,
};
use recell_gaze::synth::{NoiseModel, SynthConfig, write_session};
use recell_gaze::{BlinkConfig, BlinkSource, FilterSpec, FixationConfig};

fn chain() -> recell_kin::Chain {
    recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool())
}

fn row<'a>(rows: &'a [ComparisonRow], filter: &str) -> &'a ComparisonRow {
    rows.iter().find(|r| r.filter == filter).unwrap()
}

#[test]
fn synthetic_openface_has_the_per_eye_error_of_openface() {
    for config in [SynthConfig::default(), SynthConfig::dissertation_loop()] {
        let mut out = Vec::new();
        let (_, summary) = write_session(&config, &mut out).unwrap();
        assert!((8.0..10.5).contains(&summary.per_eye_mean_error_deg), "{summary:?}");
        assert!(summary.binocular_mean_error_deg < 0.3 * summary.per_eye_mean_error_deg, "{summary:?}");
    }
}

#[test]
fn the_nine_degrees_are_a_session_bias_not_frame_noise() {
    // Table 4.1's 9° is OpenFace's accuracy. Within a fixation each eye's
    // gaze vector barely moves from frame to frame (RMS sample-to-sample
    // angle 0.8–1.5°, outliers and blinks included), while it is ~9° off
    // the truth all along (an earlier model drew 7.5° per axis anew each
    // frame: ~15°).
    let config = SynthConfig::default();
    for (script, samples) in synthetic_sessions(&config, 1..4).unwrap() {
        let (mut sq, mut n) = ([0.0; 2], 0usize);
        for w in samples.windows(2) {
            let (i, j) = (script.segment_at(w[0].timestamp_s), script.segment_at(w[1].timestamp_s));
            let seg = &script.segments[i];
            if i != j || seg.fixation.is_none() || w[0].timestamp_s < seg.start_s + seg.saccade_s + 0.1 {
                continue;
            }
            sq[0] += w[0].gaze_0_in_camera.angle(&w[1].gaze_0_in_camera).to_degrees().powi(2);
            sq[1] += w[0].gaze_1_in_camera.angle(&w[1].gaze_1_in_camera).to_degrees().powi(2);
            n += 1;
        }
        for eye_sq in sq {
            let rms_s2s = (eye_sq / n as f64).sqrt();
            eprintln!("RMS sample-to-sample {rms_s2s:.2}°");
            assert!((0.5..2.5).contains(&rms_s2s), "RMS sample-to-sample {rms_s2s}°");
        }
    }
    let mut out = Vec::new();
    let (_, summary) = write_session(&config, &mut out).unwrap();
    assert!(summary.per_eye_mean_error_deg > 8.0, "{summary:?}");
}

#[test]
fn longer_moving_mean_is_smoother_but_lags_more() {
    let case = comparison_cases()[0];
    let filters = &comparison_filters()[..3];
    let rows = compare(&chain(), &case.synth, &case.run, filters, COMPARISON_SEEDS).unwrap();
    let (raw, m5, m10) = (row(&rows, "none"), row(&rows, "mean:5"), row(&rows, "mean:10"));
    // The dissertation: TCP about 1 s behind the raw gaze, 3 s with N = 5, 4 s with N = 10.
    assert!((0.8..1.8).contains(&raw.tcp_lag_s), "{raw:?}");
    assert!((2.0..3.4).contains(&m5.tcp_lag_s), "{m5:?}");
    assert!((3.4..5.0).contains(&m10.tcp_lag_s), "{m10:?}");
    assert!(raw.tcp_lag_s < m5.tcp_lag_s && m5.tcp_lag_s < m10.tcp_lag_s);
    assert!(raw.lag_s < m5.lag_s && m5.lag_s < m10.lag_s);
    // Each mean adds seconds of its own (the text: +2 s, then +1 s).
    assert!(m5.tcp_lag_s - raw.tcp_lag_s > 0.8 && m10.tcp_lag_s - m5.tcp_lag_s > 0.8, "{raw:?} {m5:?} {m10:?}");
    assert!(raw.jitter_rest_m > m5.jitter_rest_m && m5.jitter_rest_m > m10.jitter_rest_m);
    // "The TCP tracked the gaze more accurately in the unfiltered scenario."
    assert!(raw.tracking_error_rms_m < m5.tracking_error_rms_m, "{raw:?} {m5:?}");
    assert!(m5.tracking_error_rms_m < m10.tracking_error_rms_m, "{m5:?} {m10:?}");
    for r in &rows {
        assert!(r.max_tcp_speed_m_s <= 0.35, "{r:?}");
    }
}

#[test]
fn at_openface_rate_the_means_cannot_make_seconds_of_lag() {
    // The basis of the 2-3 Hz inference: at OpenFace's own 20-30 Hz a mean
    // of N samples T ≈ 40 ms apart adds only (N − 1) T / 2 ≈ 0.08 s and
    // 0.18 s, so the TCP stays near 1 s behind whatever the window: the
    // dissertation's 3 s and 4 s need far fewer samples per second.
    let case = comparison_cases()[2];
    let filters = &comparison_filters()[..3];
    let rows = compare(&chain(), &case.synth, &case.run, filters, COMPARISON_SEEDS).unwrap();
    let (raw, m5, m10) = (row(&rows, "none"), row(&rows, "mean:5"), row(&rows, "mean:10"));
    let (added5, added10) = (m5.lag_s - raw.lag_s, m10.lag_s - raw.lag_s);
    assert!((0.05..0.2).contains(&added5), "{added5}");
    assert!((0.15..0.4).contains(&added10), "{added10}");
    assert!(m10.tcp_lag_s < 1.6 && m10.tcp_lag_s - raw.tcp_lag_s < 0.4, "{raw:?} {m10:?}");
}

/// Sessions the One Euro verdicts are judged on: disjoint from the seeds
/// (101–132) its settings were chosen on.
const JUDGED_SEEDS: std::ops::Range<u64> = 1..33;

/// Mean gaze lag and jitter of each filter over the judged sessions of
/// `synth` (filter alone, no arm: the same numbers as a full run).
fn lag_and_jitter(case: &ComparisonCase, synth: &SynthConfig, filters: &[FilterSpec]) -> Vec<(f64, f64)> {
    let follower = recell_gaze::GazeFollower::new(chain(), case.run.follower).unwrap();
    let sessions = synthetic_sessions(synth, JUDGED_SEEDS).unwrap();
    let n = sessions.len() as f64;
    filters
        .iter()
        .map(|&filter| {
            let run = RunConfig { filter, ..case.run };
            sessions.iter().fold((0.0, 0.0), |(lag, jitter), (script, samples)| {
                let q = filter_quality(samples, script, &run, &follower).unwrap();
                (lag + q.lag_s.unwrap() / n, jitter + q.jitter_rest_m.unwrap() / n)
            })
        })
        .collect()
}

/// (lag / mean:5 lag, jitter / mean:5 jitter, added lag / mean:5 added lag)
/// of each tuned One Euro setting of `case`, with `synth`'s sessions.
fn one_euro_against_mean5(case: &ComparisonCase, synth: &SynthConfig) -> Vec<(String, f64, f64, f64)> {
    let tuned = tuned_one_euro(case.name).unwrap();
    let mut filters = vec![FilterSpec::None, FilterSpec::Mean { window: 5 }];
    filters.extend(tuned);
    let q = lag_and_jitter(case, synth, &filters);
    let ((raw_lag, _), (m5_lag, m5_jitter)) = (q[0], q[1]);
    tuned
        .iter()
        .zip(&q[2..])
        .map(|(f, &(lag, jitter))| {
            let ratios = (f.to_string(), lag / m5_lag, jitter / m5_jitter, (lag - raw_lag) / (m5_lag - raw_lag));
            eprintln!("{}: {ratios:?}", case.name);
            ratios
        })
        .collect()
}

#[test]
fn one_euro_reaches_the_mean_jitter_with_a_third_of_its_lag_on_a_steady_tracker() {
    for case in &comparison_cases()[..] {
        if !case.name.ends_with("steady tracker") {
            continue;
        }
        for (filter, lag, jitter, _) in one_euro_against_mean5(case, &case.synth) {
            assert!(jitter <= 1.0 && lag <= 1.0 / 3.0, "{}: {filter}: lag ×{lag:.2}, jitter ×{jitter:.2}", case.name);
        }
    }
}

#[test]
fn with_openface_like_noise_one_euro_does_not_reach_a_third_of_the_mean_lag() {
    // The OpenFace-like errors (frame error correlated over 0.1 s, blinks,
    // outliers): on the 32 judged sessions the settings the sweep picked on
    // 32 others keep about the mean's jitter (within 5 %) with well over
    // half its lag, at either rate, by either count of lag.
    let cases = comparison_cases();
    let (slow, fast) =
        (one_euro_against_mean5(&cases[0], &cases[0].synth), one_euro_against_mean5(&cases[2], &cases[2].synth));
    for (filter, lag, jitter, added) in slow.iter().chain(&fast) {
        assert!(!(*jitter <= 1.0 && *lag <= 1.0 / 3.0), "{filter} reaches it");
        assert!(*lag > 0.5 && *added > 0.4, "{filter}: lag ×{lag:.2}, added ×{added:.2}");
        assert!((0.9..1.05).contains(jitter), "{filter}: jitter ×{jitter:.2}");
    }
    // At the loop rate the paper's 1 Hz derivative cutoff does keep the
    // mean's jitter, with 0.6–0.7 of its lag.
    let (filter, lag, jitter, _) = &slow[0];
    assert!(*jitter <= 1.0 && (0.55..0.75).contains(lag), "{filter}: lag ×{lag:.2}, jitter ×{jitter:.2}");
}

#[test]
fn with_half_the_white_frame_noise_one_euro_reaches_it_at_the_loop_rate() {
    // The earlier model (frame error white, no blinks) with half its frame
    // noise (0.25° per axis on the binocular mean): the setting the sweep
    // picked for it on seeds 101–132 reaches the goal at 2–3 Hz.
    let case = comparison_cases()[0];
    let synth = SynthConfig { noise: NoiseModel::white().with_frame_noise_scaled(0.5), ..case.synth };
    let filters = [FilterSpec::Mean { window: 5 }, "one-euro:0.05,1,10".parse().unwrap()];
    let q = lag_and_jitter(&case, &synth, &filters);
    let ((m5_lag, m5_jitter), (lag, jitter)) = (q[0], q[1]);
    assert!(jitter <= m5_jitter && lag <= m5_lag / 3.0, "lag {lag} vs {m5_lag}, jitter {jitter} vs {m5_jitter}");
}

#[test]
fn with_half_the_frame_noise_one_euro_reaches_it_at_the_loop_rate_once_blinks_are_removed() {
    // The verdict turns on two magnitudes the sources do not give: with the
    // default's structure (frame error correlated over 0.1 s, outliers) but
    // half its frame noise, the setting the sweep picked for it on seeds
    // 101–132 reaches the goal at 2–3 Hz without the blink artefact, and
    // with it (at half size too) once the blink gate removes the blinks;
    // with the gate off it does not.
    let case = comparison_cases()[0];
    let half = case.synth.noise.with_frame_noise_scaled(0.5);
    let filters = [FilterSpec::Mean { window: 5 }, "one-euro:0.02,1,30".parse().unwrap()];
    let reaches = |case: &ComparisonCase, synth: &SynthConfig, what: &str| {
        let q = lag_and_jitter(case, synth, &filters);
        let ((m5_lag, m5_jitter), (lag, jitter)) = (q[0], q[1]);
        eprintln!("{what}: lag ×{:.2}, jitter ×{:.2}", lag / m5_lag, jitter / m5_jitter);
        jitter <= m5_jitter && lag <= m5_lag / 3.0
    };
    let quiet = SynthConfig { noise: NoiseModel { blink_drop_deg: 0.0, ..half }, ..case.synth };
    assert!(reaches(&case, &quiet, "no blinks"));
    let blinking = SynthConfig { noise: half, ..case.synth };
    assert!(reaches(&case, &blinking, "blinks removed"));
    let ungated = ComparisonCase {
        run: RunConfig { blinks: BlinkConfig { source: BlinkSource::Off, ..BlinkConfig::default() }, ..case.run },
        ..case
    };
    assert!(!reaches(&ungated, &blinking, "blinks kept"));
}

/// A tracker without any error: the reach the controller itself allows.
fn perfect_tracker() -> NoiseModel {
    NoiseModel {
        vergence_deg: 0.0,
        eye_bias_deg: 0.0,
        common_bias_deg: 0.0,
        eye_frame_deg: 0.0,
        common_deg: 0.0,
        drift_deg: 0.0,
        outlier_fraction: 0.0,
        failure_fraction: 0.0,
        low_confidence_fraction: 0.0,
        nan_fraction: 0.0,
        blink_rate_per_min: 0.0,
        blink_drop_deg: 0.0,
        ..NoiseModel::default()
    }
}

#[test]
fn fixations_reached_with_openface_like_noise_and_blinks() {
    // The bundled comparison sessions (seeds 1–8, 96 fixations per case),
    // which the fixation classifier's parameters and the speed ramp were
    // not chosen on (seeds 101–132, docs/gaze.md "Fixations reached"):
    // at least 95 of 96 at 2–3 Hz and at 20–30 Hz, raw and with mean:5,
    // blinks included, with the arm following fixations.
    let cases = comparison_cases();
    let filters = [FilterSpec::None, FilterSpec::Mean { window: 5 }];
    let reached = |case: &ComparisonCase, synth: &SynthConfig, fixations: Option<FixationConfig>| -> Vec<usize> {
        compare(&chain(), synth, &RunConfig { fixations, ..case.run }, &filters, COMPARISON_SEEDS)
            .unwrap()
            .iter()
            .map(|r| {
                assert_eq!(r.fixations, 96);
                r.fixations_reached
            })
            .collect()
    };
    let on = Some(FixationConfig::default());
    let slow = reached(&cases[0], &cases[0].synth, on);
    let fast = reached(&cases[2], &cases[2].synth, on);
    let fast_samples = reached(&cases[2], &cases[2].synth, None);
    let bound = reached(&cases[2], &SynthConfig { noise: perfect_tracker(), ..cases[2].synth }, None);
    eprintln!("2–3 Hz: {slow:?}; 20–30 Hz: {fast:?}, following samples {fast_samples:?}, perfect tracker {bound:?}");
    assert!(slow.iter().all(|&r| r >= 95), "{slow:?}");
    assert!(fast.iter().all(|&r| r >= 95), "{fast:?}");
    // An error-free tracker followed sample by sample: the controller's own reach.
    assert!(bound.iter().all(|&b| b >= 95), "{bound:?}");
}
