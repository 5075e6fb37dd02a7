//! The per-person calibration recovers the generator's known offsets (the
//! dissertation's ~9° per eye), rejects a point the operator did not look
//! at, refuses too few points, and makes a second session of the same
//! person follow better.

use recell_gaze::eval::{RunConfig, TargetMapping, evaluate, run_replay_with_mapping};
use recell_gaze::synth::{Script, SynthConfig, SynthSummary, write_session};
use recell_gaze::{CalibrationPoint, GazeFollower, GazeSample, ReaderConfig, SetupGeometry, calibrate, read_all};

fn session(config: &SynthConfig) -> (Script, SynthSummary, Vec<GazeSample>) {
    let mut out = Vec::new();
    let (script, summary) = write_session(config, &mut out).unwrap();
    let read = read_all(&out[..], "generated", &ReaderConfig::default()).unwrap();
    (script, summary, read.samples)
}

/// The fixations of a script as calibration windows (0.3 s settling).
fn points(script: &Script) -> Vec<CalibrationPoint> {
    script
        .segments
        .iter()
        .filter(|s| s.fixation.is_some())
        .map(|s| CalibrationPoint { point_xy_m: s.point_xy_m, start_s: s.start_s + s.saccade_s + 0.3, end_s: s.end_s })
        .collect()
}

#[test]
fn a_known_nine_degree_offset_is_recovered_within_half_a_degree() {
    let ray = SetupGeometry::default().ray_mapping();
    // A calibration session: 12 fixations of 8–12 s, as the dissertation's
    // tracing (the slow drift of the generator's error, 0.8° over 3 s,
    // leaves about 0.2° per axis in a two-minute session's mean).
    let at_rate = SynthConfig { rate_hz: [20.0, 30.0], ..SynthConfig::dissertation_loop() };
    for (base, what) in [(SynthConfig::dissertation_loop(), "2–3 Hz"), (at_rate, "20–30 Hz")] {
        for seed in 1..=6 {
            let (script, summary, samples) = session(&SynthConfig { seed, ..base });
            let c = calibrate(&samples, &points(&script), &ray, ray.tcp_z).unwrap();
            let plane = c.plane.expect("pose columns: offsets fitted");
            for eye in 0..2 {
                let truth = summary.eye_offset_deg[eye];
                let fit = plane.eye_offsets_deg[eye];
                let error = (fit[0] - truth[0]).hypot(fit[1] - truth[1]);
                let size = truth[0].hypot(truth[1]);
                eprintln!("{what} seed {seed} eye {eye}: error {error:.2}° of {size:.1}°");
                assert!((7.0..11.0).contains(&size), "{what} seed {seed}: offset {size}°");
                assert!(error <= 0.5, "{what} seed {seed} eye {eye}: fitted {fit:?}, true {truth:?} ({error:.2}°)");
            }
            // Residuals in degrees and on the bench.
            let r = &c.report;
            assert!(r.points_used >= 11, "{r:?}");
            assert!(r.plane_rms_deg.unwrap() < 1.5 && r.plane_rms_m.unwrap() < 0.1, "{what} seed {seed}: {r:?}");
            assert!(r.angle_rms_deg < 1.5 && r.angle_rms_m < 0.1, "{what} seed {seed}: {r:?}");
        }
    }
}

#[test]
fn a_point_not_looked_at_is_rejected_and_too_few_points_are_refused() {
    let ray = SetupGeometry::default().ray_mapping();
    let (script, _, samples) = session(&SynthConfig { seed: 2, ..SynthConfig::dissertation_loop() });
    let mut pts = points(&script);
    pts[3].point_xy_m[1] += 0.3;
    let c = calibrate(&samples, &pts, &ray, ray.tcp_z).unwrap();
    let rejected: Vec<usize> = c.report.points.iter().filter(|p| p.rejected).map(|p| p.index).collect();
    assert_eq!(rejected, vec![3], "{:?}", c.report);
    let err = calibrate(&samples, &pts[..4], &ray, ray.tcp_z).unwrap_err();
    assert!(err.to_string().contains("at least 5"), "{err}");
}

#[test]
fn a_calibration_makes_another_session_of_the_same_person_follow_better() {
    let ray = SetupGeometry::default().ray_mapping();
    let chain = recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool());
    let run = RunConfig { filter: "mean:5".parse().unwrap(), ..RunConfig::default() };
    let follower = GazeFollower::new(chain.clone(), run.follower).unwrap();
    let (mut plain_error, mut calibrated_error) = (0.0, 0.0);
    for person in 1..=4 {
        let (script, _, samples) =
            session(&SynthConfig { seed: 100 + person, person_seed: Some(person), ..SynthConfig::default() });
        let c = calibrate(&samples, &points(&script), &ray, ray.tcp_z).unwrap();
        let (task, _, task_samples) =
            session(&SynthConfig { seed: 200 + person, person_seed: Some(person), ..SynthConfig::default() });
        let plain = run_replay_with_mapping(chain.clone(), &task_samples, run, TargetMapping::Ray(ray), None).unwrap();
        let fixed =
            run_replay_with_mapping(chain.clone(), &task_samples, run, TargetMapping::Ray(ray), c.plane).unwrap();
        let angle =
            run_replay_with_mapping(chain.clone(), &task_samples, run, TargetMapping::Angle(c.angle), None).unwrap();
        let (p, f, a) = (
            evaluate(&plain, Some(&task), &follower),
            evaluate(&fixed, Some(&task), &follower),
            evaluate(&angle, Some(&task), &follower),
        );
        eprintln!(
            "person {person}: tracking error {:.3} → {:.3} (plane), {:.3} (angle); reached {:?} → {:?}, {:?}",
            p.tracking_error_rms_m.unwrap(),
            f.tracking_error_rms_m.unwrap(),
            a.tracking_error_rms_m.unwrap(),
            p.fixations_reached,
            f.fixations_reached,
            a.fixations_reached
        );
        assert!(a.tracking_error_rms_m.unwrap() < p.tracking_error_rms_m.unwrap() + 0.01);
        plain_error += p.tracking_error_rms_m.unwrap();
        calibrated_error += f.tracking_error_rms_m.unwrap();
    }
    assert!(calibrated_error < plain_error, "calibrated {calibrated_error} vs {plain_error}");
}
