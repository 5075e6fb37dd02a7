//! The MCAP recordings of base and arm runs (`recell sim NAME --out DIR`,
//! and the worst case of `recell falsify`), as Foxglove JSON messages, so
//! Foxglove and other MCAP viewers play a run back: the scene on
//! `/sim/scene`, the trace's samples on `/sim/sample`, the run's metrics on
//! `/sim/metrics`, and for the base its pose on `/tf`.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::Context;
use recell_arm::Verdict;
use recell_io::foxglove::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, LinePrimitive, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use recell_io::recording::{Recorder, RecordingError};
use recell_sim::Scenario;
use recell_sim::arm::ArmRun;
use recell_sim::world::RunResult;
use serde::Serialize;

/// Height of a person's cylinder, m.
const PERSON_HEIGHT_M: f64 = 1.7;
/// Height of the base's and the obstacles' cylinders, m.
const BODY_HEIGHT_M: f64 = 0.4;

fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn yaw(rad: f64) -> Quaternion {
    Quaternion { x: 0.0, y: 0.0, z: (0.5 * rad).sin(), w: (0.5 * rad).cos() }
}

fn at(x: f64, y: f64, z: f64) -> Pose {
    Pose { position: v3(x, y, z), orientation: Quaternion::default() }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// An upright cylinder of `radius` standing on the floor at (x, y).
fn upright(x: f64, y: f64, radius: f64, height: f64, color: Color) -> CylinderPrimitive {
    CylinderPrimitive {
        pose: at(x, y, 0.5 * height),
        size: v3(2.0 * radius, 2.0 * radius, height),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

fn entity(t_s: f64, frame: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Timestamp::from_secs(t_s),
        frame_id: frame.into(),
        id: id.into(),
        ..SceneEntity::default()
    }
}

/// Writes the recording of `result` (run with samples kept) of scenario `s` to `path`.
pub fn write_base(path: &Path, s: &Scenario, result: &RunResult) -> anyhow::Result<()> {
    let context = || format!("writing {}", path.display());
    let mut rec = Recorder::create(path).with_context(context)?;
    let robot_r = result.metrics.safety_radius_m;
    // What does not move: obstacles, tables and the goal, once.
    let mut fixed = entity(0.0, "world", "fixed");
    for o in &s.obstacles {
        fixed.cylinders.push(upright(o.center[0], o.center[1], o.radius_m, BODY_HEIGHT_M, rgba(0.4, 0.4, 0.4, 0.9)));
    }
    for t in &s.tables {
        fixed.cubes.push(CubePrimitive {
            pose: Pose { position: v3(t.center[0], t.center[1], 0.45), orientation: yaw(t.heading_deg.to_radians()) },
            size: v3(t.size_m[0], t.size_m[1], 0.9),
            color: rgba(0.55, 0.4, 0.25, 0.9),
        });
    }
    fixed.spheres.push(SpherePrimitive {
        pose: at(s.goal.position[0], s.goal.position[1], 0.05),
        size: v3(0.1, 0.1, 0.1),
        color: rgba(0.0, 0.62, 0.45, 1.0),
    });
    rec.foxglove("/sim/scene", 0.0, &SceneUpdate { deletions: Vec::new(), entities: vec![fixed] })
        .with_context(context)?;
    for p in &result.samples {
        let transforms = FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: Timestamp::from_secs(p.t_s),
                parent_frame_id: "world".into(),
                child_frame_id: "base_link".into(),
                translation: v3(p.x_m, p.y_m, 0.0),
                rotation: yaw(p.heading_rad),
            }],
        };
        rec.foxglove("/tf", p.t_s, &transforms).with_context(context)?;
        let stopped = p.v_m_s == 0.0 && p.omega_rad_s == 0.0;
        let mut base = entity(p.t_s, "base_link", "base");
        let colour = if p.clearance_m < 0.0 {
            rgba(0.8, 0.0, 0.0, 0.9)
        } else if stopped {
            rgba(0.9, 0.6, 0.0, 0.9)
        } else {
            rgba(0.0, 0.45, 0.7, 0.9)
        };
        base.cylinders.push(upright(0.0, 0.0, robot_r, BODY_HEIGHT_M, colour));
        // The heading: a small box at the front.
        base.cubes.push(CubePrimitive {
            pose: at(0.8 * robot_r, 0.0, BODY_HEIGHT_M + 0.02),
            size: v3(0.2 * robot_r, 0.1, 0.04),
            color: rgba(1.0, 1.0, 1.0, 1.0),
        });
        let mut moving = entity(p.t_s, "world", "moving");
        for ((x, y), spec) in p.people.iter().zip(&s.people) {
            moving.cylinders.push(upright(*x, *y, spec.radius_m, PERSON_HEIGHT_M, rgba(0.8, 0.47, 0.65, 0.8)));
        }
        for (x, y) in &p.attractors {
            moving.spheres.push(SpherePrimitive {
                pose: at(*x, *y, 0.05),
                size: v3(0.12, 0.12, 0.12),
                color: rgba(0.9, 0.62, 0.0, 1.0),
            });
        }
        write_sample(&mut rec, p.t_s, vec![base, moving], p).with_context(context)?;
    }
    let end_s = result.samples.last().map_or(0.0, |p| p.t_s);
    finish(rec, end_s, &result.metrics).with_context(context)
}

/// Records one sample: its scene entities and the sample itself.
fn write_sample(
    rec: &mut Recorder<BufWriter<File>>,
    t_s: f64,
    entities: Vec<SceneEntity>,
    sample: &impl Serialize,
) -> Result<(), RecordingError> {
    rec.foxglove("/sim/scene", t_s, &SceneUpdate { deletions: Vec::new(), entities })?;
    rec.json("/sim/sample", t_s, sample)
}

/// Records the run's metrics at its end and closes the recording.
fn finish(mut rec: Recorder<BufWriter<File>>, end_s: f64, metrics: &impl Serialize) -> Result<(), RecordingError> {
    rec.json("/sim/metrics", end_s, metrics)?;
    rec.finish()?;
    Ok(())
}

/// Writes the recording of an arm run to `path`: the robot's spheres
/// (blue; orange while the supervisor limits the arm, red while it stops
/// it), the people's true capsules, the TCP and its reference on
/// `/sim/scene`, each trace sample on `/sim/sample` (50 Hz and at every
/// verdict change) and the metrics on `/sim/metrics`.
pub fn write_arm(path: &Path, run: &ArmRun) -> anyhow::Result<()> {
    let context = || format!("writing {}", path.display());
    let mut rec = Recorder::create(path).with_context(context)?;
    for p in &run.samples {
        let mut robot = entity(p.t_s, "world", "robot");
        let colour = match p.verdict {
            Verdict::Pass => rgba(0.0, 0.45, 0.7, 0.7),
            Verdict::Limited => rgba(0.9, 0.6, 0.0, 0.8),
            Verdict::ProtectiveStop => rgba(0.8, 0.0, 0.0, 0.8),
        };
        for [x, y, z, r] in &p.spheres_m {
            robot.spheres.push(SpherePrimitive {
                pose: at(*x, *y, *z),
                size: v3(2.0 * r, 2.0 * r, 2.0 * r),
                color: colour,
            });
        }
        let dot =
            |q: [f64; 3], color| SpherePrimitive { pose: at(q[0], q[1], q[2]), size: v3(0.03, 0.03, 0.03), color };
        robot.spheres.push(dot(p.tcp_m, rgba(0.0, 0.62, 0.45, 1.0)));
        robot.spheres.push(dot(p.reference_m, rgba(0.0, 0.0, 0.0, 1.0)));
        let mut people = entity(p.t_s, "world", "people");
        let skin = rgba(0.8, 0.47, 0.65, 0.6);
        for [ax, ay, az, bx, by, bz, r] in &p.people_capsules_m {
            people.lines.push(LinePrimitive {
                line_type: 0,
                pose: Pose::default(),
                thickness: 2.0 * r,
                scale_invariant: false,
                points: vec![v3(*ax, *ay, *az), v3(*bx, *by, *bz)],
                color: skin,
                colors: Vec::new(),
                indices: Vec::new(),
            });
            for (x, y, z) in [(*ax, *ay, *az), (*bx, *by, *bz)] {
                people.spheres.push(SpherePrimitive {
                    pose: at(x, y, z),
                    size: v3(2.0 * r, 2.0 * r, 2.0 * r),
                    color: skin,
                });
            }
        }
        write_sample(&mut rec, p.t_s, vec![robot, people], p).with_context(context)?;
    }
    let end_s = run.samples.last().map_or(0.0, |p| p.t_s);
    finish(rec, end_s, &run.metrics).with_context(context)
}
