//! The structure of the synthetic OpenFace errors that the sources support:
//! the frame error is correlated over frames (OpenFace starts each frame's
//! landmark search from the previous frame's, issues #374, #817) with the
//! model's correlation time, and blinks pull the gaze down (#73, #834) on
//! rows OpenFace reports as tracked.

use nalgebra::{Point3, Vector3};
use recell_gaze::GazeSample;
use recell_gaze::eval::synthetic_sessions;
use recell_gaze::synth::{NoiseModel, Script, SynthConfig, gaze_angles};

/// A model with only the chosen frame-to-frame parts: no biases, drift,
/// outliers, blinks or bad rows.
fn only_frame_error(tau_s: f64) -> NoiseModel {
    NoiseModel {
        eye_bias_deg: 0.0,
        common_bias_deg: 0.0,
        drift_deg: 0.0,
        outlier_fraction: 0.0,
        failure_fraction: 0.0,
        low_confidence_fraction: 0.0,
        nan_fraction: 0.0,
        blink_rate_per_min: 0.0,
        blink_drop_deg: 0.0,
        frame_tau_s: tau_s,
        ..NoiseModel::default()
    }
}

/// Per-axis error (OpenFace angles of the binocular mean minus those of the
/// true direction from the head to the gaze point), deg, of the samples at
/// rest, grouped by fixation.
fn errors_at_rest(config: &SynthConfig, script: &Script, samples: &[GazeSample]) -> Vec<Vec<[f64; 2]>> {
    let base_from_camera = config.geometry.base_from_camera();
    let camera_from_base = base_from_camera.inverse();
    let mut by_fixation: Vec<Vec<[f64; 2]>> = vec![Vec::new(); script.segments.len()];
    for s in samples {
        let i = script.segment_at(s.timestamp_s);
        let seg = &script.segments[i];
        if seg.fixation.is_none() || s.timestamp_s < seg.start_s + seg.saccade_s + 0.1 {
            continue;
        }
        let head = base_from_camera * Point3::from(s.head.expect("pose columns").position_in_camera_m);
        let p = script.point_at(s.timestamp_s);
        let truth: Vector3<f64> = camera_from_base.rotation * (Point3::new(p.x, p.y, 0.0) - head);
        let (tx, ty) = gaze_angles(&truth);
        let (mx, my) = gaze_angles(&(s.gaze_0_in_camera + s.gaze_1_in_camera));
        by_fixation[i].push([(mx - tx).to_degrees(), (my - ty).to_degrees()]);
    }
    by_fixation
}

/// Standard deviation and lag-1 autocorrelation per axis of the errors
/// about each fixation's mean, over consecutive samples of a fixation.
fn std_and_autocorrelation(groups: &[Vec<[f64; 2]>]) -> ([f64; 2], [f64; 2]) {
    let (mut var, mut cov, mut n, mut pairs) = ([0.0; 2], [0.0; 2], 0usize, 0usize);
    for g in groups.iter().filter(|g| g.len() > 2) {
        let m = [0, 1].map(|c| g.iter().map(|e| e[c]).sum::<f64>() / g.len() as f64);
        for c in 0..2 {
            var[c] += g.iter().map(|e| (e[c] - m[c]).powi(2)).sum::<f64>();
            cov[c] += g.windows(2).map(|w| (w[0][c] - m[c]) * (w[1][c] - m[c])).sum::<f64>();
        }
        n += g.len();
        pairs += g.len() - 1;
    }
    let std = [0, 1].map(|c| (var[c] / n as f64).sqrt());
    let r = [0, 1].map(|c| (cov[c] / pairs as f64) / (var[c] / n as f64));
    (std, r)
}

#[test]
fn the_frame_error_is_correlated_over_frames_at_openface_rate() {
    let model = only_frame_error(NoiseModel::default().frame_tau_s);
    let config = SynthConfig { noise: model, ..SynthConfig::default() };
    let mut groups = Vec::new();
    for (script, samples) in synthetic_sessions(&config, 1..4).unwrap() {
        groups.extend(errors_at_rest(&config, &script, &samples));
    }
    let (std, r) = std_and_autocorrelation(&groups);
    // 0.5° per axis on the binocular mean, e^(−Δt/τ) ≈ e^(−0.04/0.1) ≈ 0.67
    // from one frame (20–30 Hz) to the next.
    let expected = (-0.04 / model.frame_tau_s).exp();
    for c in 0..2 {
        assert!((0.4..0.6).contains(&std[c]), "axis {c}: std {:.3}°", std[c]);
        assert!((r[c] - expected).abs() < 0.12, "axis {c}: lag-1 autocorrelation {:.2} (expected {expected:.2})", r[c]);
    }
    // The RMS frame-to-frame change this gives, about 0.4° per axis, as the
    // model's own formula says.
    let s2s = model.binocular_frame_s2s_deg(0.04);
    assert!((0.35..0.45).contains(&s2s), "{s2s}");
}

#[test]
fn a_white_frame_error_and_the_loop_rate_show_no_correlation() {
    // The earlier model drew the frame error anew each frame; and the
    // dissertation loop, reading a row every 0.3–0.5 s, sees the default's
    // 0.1 s correlation as white (e^(−4) ≈ 0.02).
    for config in [
        SynthConfig { noise: only_frame_error(0.0), ..SynthConfig::default() },
        SynthConfig { noise: only_frame_error(NoiseModel::default().frame_tau_s), ..SynthConfig::dissertation_loop() },
    ] {
        let mut groups = Vec::new();
        for (script, samples) in synthetic_sessions(&config, 1..4).unwrap() {
            groups.extend(errors_at_rest(&config, &script, &samples));
        }
        let (std, r) = std_and_autocorrelation(&groups);
        for c in 0..2 {
            assert!((0.4..0.6).contains(&std[c]), "axis {c}: std {:.3}°", std[c]);
            assert!(r[c].abs() < 0.1, "axis {c}: lag-1 autocorrelation {:.2}", r[c]);
        }
    }
}

#[test]
fn blinks_pull_the_gaze_down_on_tracked_rows() {
    let blinks = NoiseModel { eye_frame_deg: 0.02, common_deg: 0.02, ..only_frame_error(0.0) };
    let model = NoiseModel {
        blink_rate_per_min: NoiseModel::default().blink_rate_per_min,
        blink_duration_s: NoiseModel::default().blink_duration_s,
        blink_drop_deg: NoiseModel::default().blink_drop_deg,
        ..blinks
    };
    let config = SynthConfig { noise: model, ..SynthConfig::default() };
    let (mut down, mut up, mut sideways, mut rows) = (0usize, 0usize, 0usize, 0usize);
    for (script, samples) in synthetic_sessions(&config, 1..5).unwrap() {
        for e in errors_at_rest(&config, &script, &samples).iter().flatten() {
            rows += 1;
            // OpenFace's y points down in the image: down is +y.
            down += usize::from(e[1] > model.blink_drop_deg / 2.0);
            up += usize::from(e[1] < -model.blink_drop_deg / 2.0);
            sideways += usize::from(e[0].abs() > 0.5);
        }
    }
    // A half sine of 0.2 s twelve times a minute is over half its drop for
    // 2/3 of its duration: 12/60 · 0.2 · 2/3 ≈ 2.7 % of the time.
    let fraction = down as f64 / rows as f64;
    assert!((0.015..0.04).contains(&fraction), "{down} of {rows} rows");
    assert_eq!((up, sideways), (0, 0));
    // Without blinks no row is that far down.
    let quiet = SynthConfig { noise: blinks, ..SynthConfig::default() };
    for (script, samples) in synthetic_sessions(&quiet, 1..3).unwrap() {
        assert!(errors_at_rest(&quiet, &script, &samples).iter().flatten().all(|e| e[1].abs() < 0.5));
    }
}
