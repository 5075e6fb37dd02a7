//! Section 4.3.4 as a scenario: on the dissertation loop's sample rate a
//! longer moving mean is smoother but lags more (about 1 s raw, 3 s with 5
//! samples, 4 s with 10, TCP behind the gaze); One Euro settings reach the
//! 5-sample mean's jitter with at most a third of its lag when the tracker
//! is steady; and the synthetic OpenFace has the ~9° per-eye error of 4.1.2.

use recell_gaze::eval::{COMPARISON_SEEDS, ComparisonRow, compare, comparison_cases, comparison_filters};
use recell_gaze::synth::{SynthConfig, write_session};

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
fn longer_moving_mean_is_smoother_but_lags_more() {
    let case = comparison_cases()[0];
    let filters = &comparison_filters()[..3];
    let rows = compare(&chain(), &case.synth, &case.run, filters, COMPARISON_SEEDS).unwrap();
    let (raw, m5, m10) = (row(&rows, "none"), row(&rows, "mean:5"), row(&rows, "mean:10"));
    // The dissertation: TCP about 1 s behind the raw gaze, 3 s with N = 5, 4 s with N = 10.
    assert!((0.8..1.8).contains(&raw.tcp_lag_s), "{raw:?}");
    assert!((2.0..3.4).contains(&m5.tcp_lag_s), "{m5:?}");
    assert!((3.4..5.0).contains(&m10.tcp_lag_s), "{m10:?}");
    assert!(raw.lag_s < m5.lag_s && m5.lag_s < m10.lag_s);
    assert!(raw.jitter_rest_m > m5.jitter_rest_m && m5.jitter_rest_m > m10.jitter_rest_m);
    // "The TCP tracked the gaze more accurately in the unfiltered scenario."
    assert!(raw.tracking_error_rms_m < m5.tracking_error_rms_m, "{raw:?} {m5:?}");
    assert!(m5.tracking_error_rms_m < m10.tracking_error_rms_m, "{m5:?} {m10:?}");
    for r in &rows {
        assert!(r.max_tcp_speed_m_s <= 0.35, "{r:?}");
    }
}

#[test]
fn one_euro_reaches_the_mean_jitter_with_a_third_of_its_lag_on_a_steady_tracker() {
    let cases = comparison_cases();
    for (case, euro) in [(cases[1], "one-euro:0.02,1.5"), (cases[3], "one-euro:0.5,4")] {
        let filters: Vec<_> = comparison_filters()
            .into_iter()
            .filter(|f| {
                let s = f.to_string();
                s == "mean:5" || s == euro
            })
            .collect();
        let rows = compare(&chain(), &case.synth, &case.run, &filters, COMPARISON_SEEDS).unwrap();
        let (m5, e) = (row(&rows, "mean:5"), row(&rows, euro));
        assert!(e.jitter_rest_m <= m5.jitter_rest_m, "{}: {e:?} vs {m5:?}", case.name);
        assert!(e.lag_s <= m5.lag_s / 3.0, "{}: {e:?} vs {m5:?}", case.name);
    }
}
