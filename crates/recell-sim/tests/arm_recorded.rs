//! Recorded people as the arm's operator: generated body-tracker sessions
//! with the artefacts real Kinect recordings show (frame intervals of
//! 28–68 ms with dropped frames, bone lengths changing frame to frame, a
//! 12 cm joint glitch within 40 ms, two people, no timestamps), replayed
//! through the jump rule and the bone envelope, with every contact
//! classified.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recell_body::guard::{JumpGuardConfig, JumpRule};
use recell_body::{BodyRecording, NTU_FRAME_RATE_HZ, TrackedBody, read_ntu};
use recell_core::skeleton::{JOINT_COUNT, JointId, SkeletonFrame};
use recell_sim::arm::operator::{ReachMotion, Side, WalkMotion};
use recell_sim::arm::{ArmRun, ArmScenario, ContactKind, RecordedPeople, RecordingFit, RecordingView, run_recorded};

const OPERATOR: u64 = 72_057_594_037_931_101;
const COLLEAGUE: u64 = 72_057_594_037_931_345;

/// Where the recording's camera stood (a Kinect on a tripod behind the bench).
fn world_from_camera() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(2.6, 0.4, 1.5), UnitQuaternion::from_euler_angles(-1.75, 0.05, -1.45))
}

/// The artefacts a session carries.
#[derive(Clone, Copy)]
struct Artefacts {
    /// Frame intervals drawn from 28–68 ms (otherwise 33.3 ms).
    irregular: bool,
    /// The forearm's length varies frame to frame (± 0.019 m, once 0.119 m).
    bones: bool,
    /// This long after the reach starts, the left hand jumps 12 cm towards
    /// the robot's nearest sphere for one frame.
    glitch_s: Option<f64>,
    /// A colleague walks past behind the operator.
    colleague: bool,
}

/// The operator of `franka-exp-1`: spine base 1.2 m from the arm's base,
/// reaching with the left arm towards the robot's path and back, swaying.
fn operator_reach(start_s: f64) -> ReachMotion {
    ReachMotion {
        spine_base_m: [1.2, -0.05, 1.0],
        facing_deg: 180.0,
        arm: Side::Left,
        target_m: [0.66, -0.12, 1.22],
        start_s,
        extend_s: 1.2,
        hold_s: 3.0,
        retract_s: 1.2,
    }
}

/// A generated session of `duration_s`, in the camera frame.
fn session(seed: u64, duration_s: f64, a: Artefacts) -> BodyRecording {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let reach = operator_reach(3.0 + rng.random_range(0.0..2.0));
    let glitch_s = a.glitch_s.map(|g| reach.start_s + g);
    let walk = WalkMotion { from_m: [2.2, -2.0, 1.0], to_m: [2.2, 2.0, 1.0], start_s: 1.0, speed_m_s: 1.1 };
    let camera_from_world = world_from_camera().inverse();
    let mut bodies = Vec::new();
    let mut t = 0.0;
    let mut frame_index = 0;
    let mut glitch_done = false;
    while t <= duration_s {
        let sway = Vector3::new(0.02 * (0.9 * t).sin(), 0.015 * (1.3 * t).cos(), 0.0);
        let mut operator = reach.skeleton_at(t);
        for p in operator.joints.iter_mut() {
            *p += sway + Vector3::from_fn(|_, _| rng.random_range(-0.004..0.004));
        }
        if a.bones {
            // Kinect's forearm length wanders: move the wrist (and hand) along the forearm.
            let elbow = operator.joint(JointId::ElbowLeft);
            let wrist = operator.joint(JointId::WristLeft);
            let length = (wrist - elbow).norm();
            let want = if frame_index == 60 { 0.119 } else { 0.231 + 0.019 * rng.random_range(-1.7..1.7) };
            let shift = (wrist - elbow) / length * (want - length);
            for j in [JointId::WristLeft, JointId::HandLeft, JointId::HandTipLeft, JointId::ThumbLeft] {
                operator.joints[j.index()] += shift;
            }
        }
        if let Some(g) = glitch_s
            && t >= g
            && !glitch_done
        {
            // A joint glitch: the left hand 12 cm towards the robot's tool, one frame.
            glitch_done = true;
            let towards = (Point3::new(0.55, -0.15, 1.12) - operator.joint(JointId::HandLeft)).normalize();
            for j in [JointId::WristLeft, JointId::HandLeft, JointId::HandTipLeft, JointId::ThumbLeft] {
                operator.joints[j.index()] += towards * 0.12;
            }
        }
        let mut push = |id: u64, f: &SkeletonFrame| {
            let mut cam = f.transformed(&camera_from_world);
            cam.time_s = t;
            bodies.push(TrackedBody { body_id: id, frame_index, skeleton: cam });
        };
        push(OPERATOR, &operator);
        if a.colleague {
            push(COLLEAGUE, &walk.skeleton_at(t));
        }
        frame_index += 1;
        // The glitch comes within 40 ms: the frame after it is at most 40 ms later.
        let near_glitch = glitch_s.is_some_and(|g| (t - g).abs() < 0.08);
        t += if a.irregular && !near_glitch { rng.random_range(0.028..0.068) } else { 1.0 / 30.0 };
    }
    BodyRecording { frames: frame_index, bodies }
}

/// `franka-exp-1`, shortened, with its supervisor as bundled.
fn scenario(max_time_s: f64) -> ArmScenario {
    let mut s = ArmScenario::bundled("franka-exp-1").unwrap();
    s.max_time_s = max_time_s;
    s
}

/// The recording alone as what the arm sees (the tables of docs/operator.md).
fn replay(recording: BodyRecording, rule: Option<JumpRule>, fit: RecordingFit, max_time_s: f64) -> ArmRun {
    replay_seen(recording, rule, fit, max_time_s, RecordingView::RecordingAlone)
}

fn replay_seen(
    recording: BodyRecording,
    rule: Option<JumpRule>,
    fit: RecordingFit,
    max_time_s: f64,
    view: RecordingView,
) -> ArmRun {
    let guard = match rule {
        Some(rule) => JumpGuardConfig { rule, ..JumpGuardConfig::default() },
        // No rule: no speed is implausible.
        None => JumpGuardConfig { max_speed_m_s: f64::INFINITY, ..JumpGuardConfig::default() },
    };
    let people =
        RecordedPeople { recording, world_from_camera: world_from_camera(), fit, guard, bone_window_s: 1.0, view };
    run_recorded(&scenario(max_time_s), 1, None, &people).unwrap()
}

const ALL: Artefacts = Artefacts { irregular: true, bones: true, glitch_s: Some(1.1), colleague: true };

#[test]
fn both_people_are_followed_and_a_glitch_into_the_arm_is_a_sensor_artefact() {
    let r = replay(session(3, 16.0, ALL), Some(JumpRule::HoldOneFrame), RecordingFit::Trim, 14.0);
    let m = &r.metrics;
    let rec = m.recording.unwrap();
    assert_eq!(rec.other_people, 1, "the colleague");
    assert_eq!(m.person_min_distance_m.len(), 2);
    assert!(m.person_min_distance_m[1].is_finite() && m.person_min_distance_m[1] > 0.5);
    assert!(rec.held_joints >= 4, "the glitch's four joints are held: {rec:?}");
    for c in &m.contacts {
        assert_ne!(c.kind, ContactKind::RobotApproaching, "{c:?}");
    }
    // The glitch's frame reaches into the arm: a contact, but an artefact.
    let artefact = m.contacts.iter().find(|c| c.kind == ContactKind::SensorArtefact).expect("{m:?}");
    assert_eq!(artefact.person, 0);
    assert!(artefact.end_s - artefact.start_s < 0.07, "one frame: {artefact:?}");
    assert!(artefact.robot_speed_towards_m_s <= 0.005, "{artefact:?}");
}

/// The implausible-jump rule's effect, on sessions with every artefact and
/// on the same sessions at a steady 30 Hz (`cargo test … -- --nocapture`
/// prints the figures of docs/operator.md).
#[test]
fn the_jump_rule_turns_glitch_contacts_into_artefacts_and_stops_the_arm_on_stop() {
    let steady = Artefacts { irregular: false, ..ALL };
    for (label, a) in [("all artefacts", ALL), ("steady 30 Hz", steady)] {
        for (name, rule) in [("none", None), ("hold", Some(JumpRule::HoldOneFrame)), ("stop", Some(JumpRule::Stop))] {
            let (mut stops, mut jump_ticks, mut min, mut kinds) = (0, 0, f64::INFINITY, [0; 3]);
            let mut fastest = f64::NEG_INFINITY;
            for seed in 1..=4 {
                let m = replay(session(seed, 14.0, a), rule, RecordingFit::Trim, 12.0).metrics;
                let rec = m.recording.unwrap();
                stops += m.protective_stops;
                jump_ticks += rec.jump_stop_ticks;
                min = min.min(m.min_distance_m);
                kinds[0] += m.contacts_robot_approaching;
                kinds[1] += m.contacts_person_moving_in;
                kinds[2] += m.contacts_sensor_artefact;
                fastest = m.contacts.iter().map(|c| c.robot_speed_towards_m_s).fold(fastest, f64::max);
                match rule {
                    None => assert_eq!((rec.flagged_frames, m.contacts_sensor_artefact), (0, 0)),
                    Some(_) => assert!(m.contacts_sensor_artefact >= 1, "seed {seed} {name}: {:?}", m.contacts),
                }
                if rule == Some(JumpRule::Stop) {
                    assert!(rec.jump_stop_ticks > 0, "the glitch stops the arm");
                }
                assert_eq!(m.contacts_robot_approaching, 0, "{label} {name} seed {seed}: {:?}", m.contacts);
            }
            eprintln!(
                "{label:14} rule {name:4}: protective stops {stops:4}, jump-stop ticks {jump_ticks:3}, \
                 min separation {min:+.3} m, contacts approaching/moving-in/artefact {kinds:?}, \
                 fastest robot speed towards the person at a contact {fastest:+.3} m/s"
            );
        }
    }
}

#[test]
fn no_contact_has_the_robot_moving_towards_the_person() {
    for seed in 1..=4 {
        for rule in [JumpRule::HoldOneFrame, JumpRule::Stop] {
            let r = replay(session(seed, 14.0, ALL), Some(rule), RecordingFit::Trim, 12.0);
            let m = &r.metrics;
            eprintln!(
                "seed {seed} {rule:?}: min {:.3} m, stops {}, contacts {:?}",
                m.min_distance_m,
                m.protective_stops,
                m.contacts.iter().map(|c| (c.kind, c.robot_speed_towards_m_s)).collect::<Vec<_>>()
            );
            assert_eq!(m.contacts_robot_approaching, 0, "seed {seed} {rule:?}: {:?}", m.contacts);
        }
    }
}

#[test]
fn when_frames_stop_the_arm_stops_within_one_tick() {
    // A 5 s recording in a 9 s run, trimmed: the frames stop.
    let plain = Artefacts { irregular: false, bones: true, glitch_s: None, colleague: true };
    let recording = session(5, 5.0, plain);
    let last_s = recording.bodies.last().unwrap().skeleton.time_s - 0.5;
    let r = replay(recording.clone(), Some(JumpRule::HoldOneFrame), RecordingFit::Trim, 9.0);
    let dt = 1.0 / r.metrics.rate_hz;
    let stale: Vec<_> = r.decisions.iter().filter(|d| d.reason == recell_arm::StopReason::StaleOperator).collect();
    let first = stale.first().expect("frames stopping must stop the arm");
    assert!(first.operator_age_s > 0.1 && first.operator_age_s <= 0.1 + dt + 1e-9, "age {}", first.operator_age_s);
    assert!((first.time_s - (last_s + 0.1)).abs() <= dt + 1e-9, "{} vs last frame {last_s}", first.time_s);
    assert!(
        r.decisions
            .iter()
            .filter(|d| d.time_s > first.time_s)
            .all(|d| d.verdict == recell_arm::Verdict::ProtectiveStop)
    );
    // Looped, the frames never stop.
    let looped = replay(recording, Some(JumpRule::HoldOneFrame), RecordingFit::Loop, 9.0);
    assert!(looped.metrics.first_stale_stop_s.is_none(), "{:?}", looped.metrics.first_stale_stop_s);
}

#[test]
fn a_recording_without_timestamps_replays_at_the_nominal_rate() {
    // An NTU file: no timestamps, frames at 30 Hz.
    let rec = session(7, 8.0, Artefacts { irregular: false, bones: true, glitch_s: None, colleague: true });
    let mut text = format!("{}\n", rec.frames);
    for f in 0..rec.frames {
        let bodies: Vec<_> = rec.bodies.iter().filter(|b| b.frame_index == f).collect();
        text += &format!("{}\n", bodies.len());
        for b in bodies {
            text += &format!("{} 0 1 1 1 1 0 0.01 -0.03 2\n{JOINT_COUNT}\n", b.body_id);
            for p in &b.skeleton.joints {
                text += &format!("{:.5} {:.5} {:.5} 260 190 1003 580 0.1 0 0.99 0 2\n", p.x, p.y, p.z);
            }
        }
    }
    let ntu = read_ntu(&text, "S001C001P001R001A001.skeleton", NTU_FRAME_RATE_HZ).unwrap();
    let r = replay(ntu, Some(JumpRule::HoldOneFrame), RecordingFit::Loop, 10.0);
    let m = &r.metrics;
    assert_eq!(m.recording.unwrap().other_people, 1);
    assert!(m.first_stale_stop_s.is_none(), "30 Hz frames are never stale");
    assert_eq!(m.contacts_robot_approaching, 0, "{:?}", m.contacts);
}

#[test]
fn seen_by_the_scenarios_cameras_and_fused_the_recording_is_kept_at_least_as_safe() {
    // The recording as the people's motion, observed by franka-exp-1's
    // cameras (each with its own pose, rate, latency and noise) and fused,
    // against the recording alone as the arm's input: the same sessions,
    // every artefact. Fused, the cameras' steady frames replace the
    // recording's dropped ones, so the stale-data stops go, and the
    // separation is kept at least as well.
    for seed in 1..=2 {
        let alone = replay(session(seed, 14.0, ALL), Some(JumpRule::HoldOneFrame), RecordingFit::Trim, 12.0);
        let fused = replay_seen(
            session(seed, 14.0, ALL),
            Some(JumpRule::HoldOneFrame),
            RecordingFit::Trim,
            12.0,
            RecordingView::Cameras,
        );
        let (a, f) = (&alone.metrics, &fused.metrics);
        for (what, m) in [("alone", a), ("fused", f)] {
            eprintln!(
                "seed {seed} {what}: min {:.3} m, stops {}, contacts {:?}",
                m.min_distance_m,
                m.protective_stops,
                m.contacts.iter().map(|c| (c.kind, c.robot_speed_towards_m_s)).collect::<Vec<_>>()
            );
        }
        assert_eq!(f.contacts_robot_approaching, 0, "seed {seed}: {:?}", f.contacts);
        assert!(
            f.min_distance_m >= a.min_distance_m - 0.005,
            "seed {seed}: {} vs {}",
            f.min_distance_m,
            a.min_distance_m
        );
        assert_eq!(f.person_min_distance_m.len(), 2, "the colleague is seen by the cameras too");
        assert!(f.person_min_distance_m[1].is_finite());
        assert!(f.first_stale_stop_s.is_none(), "the cameras' frames never go stale: {:?}", f.first_stale_stop_s);
        assert!(a.first_stale_stop_s.is_some(), "the recording's dropped frames do");
    }
    // Trimmed: when the recording ends the people are gone, the cameras'
    // frames stop, and the arm stops.
    let plain = Artefacts { irregular: false, bones: true, glitch_s: None, colleague: true };
    let recording = session(5, 5.0, plain);
    let last_s = recording.bodies.last().unwrap().skeleton.time_s - 0.5;
    let r = replay_seen(recording, Some(JumpRule::HoldOneFrame), RecordingFit::Trim, 9.0, RecordingView::Cameras);
    let stop = r.metrics.first_stale_stop_s.expect("the arm stops when the people are gone");
    assert!(stop > last_s && stop < last_s + 1.0, "stopped at {stop}, last frame {last_s}");
    assert!(r.decisions.iter().filter(|d| d.time_s > stop).all(|d| d.verdict == recell_arm::Verdict::ProtectiveStop));
}
