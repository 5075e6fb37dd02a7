//! Synthetic "measured" runs: the model with known parameters driven by the
//! test trajectories of Tables 3.3–3.4 — nearly straight runs (I) and a curve
//! of 1.25 m radius (C), at most 1.0 m/s, with (Y) and without (N) motion of
//! the arm's first joint — sampled like the Optitrack system (120 Hz, 0.5 mm
//! noise) in a motion-capture frame that differs from the MiR frame, plus
//! the three calibration points of section 3.5.2.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use recell_kin::Chain;
use recell_kin::rnea::ArmInertials;

use crate::DynError;
use crate::calibration::{CalibrationPoints, run_in_mir_frame};
use crate::identify::PreparedRun;
use crate::model::BaseModel;
use crate::params::{BaseParams, ParamId};
use crate::runs::Run;
use crate::sim::{ArmSeries, Inputs, Simulator, VelocitySeries};

/// Shape of a test trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Nearly straight (label I).
    Straight,
    /// Straight, a 90° curve of 1.25 m radius, straight (label C).
    Curve,
    /// A designed excitation (label O): one and a half laps of a circle of
    /// 1.25 m radius at 1.0 m/s, 12 s at speed inside a 2.5 m square, so
    /// the slow states of the drives (the current loop's integral, time
    /// constant (R + K_p)/K_i,i ≈ 4.6 s) settle while the base is measured.
    Circle,
    /// A designed excitation (label S): straight, the set speed stepping
    /// 0.3 → 1.0 → 0.5 → 1.0 m/s with 0.1 s ramps, each step a transient of
    /// the drives.
    SpeedSteps,
}

/// One test of Tables 3.3–3.4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Test name.
    pub name: &'static str,
    /// Trajectory type.
    pub shape: Shape,
    /// Whether the arm's first joint moves.
    pub arm_moves: bool,
    /// True for the estimation runs, false for validation.
    pub estimation: bool,
    /// Which of the runs of the same type (0, 1, 2): varies speed and ramps.
    pub variant: usize,
}

/// The eight tests: IN1–3 (estimation), CN1–2, IY1–2, CY1 (validation).
pub const SCENARIOS: [Scenario; 8] = [
    Scenario { name: "IN1", shape: Shape::Straight, arm_moves: false, estimation: true, variant: 0 },
    Scenario { name: "IN2", shape: Shape::Straight, arm_moves: false, estimation: true, variant: 1 },
    Scenario { name: "IN3", shape: Shape::Straight, arm_moves: false, estimation: true, variant: 2 },
    Scenario { name: "CN1", shape: Shape::Curve, arm_moves: false, estimation: false, variant: 0 },
    Scenario { name: "CN2", shape: Shape::Curve, arm_moves: false, estimation: false, variant: 1 },
    Scenario { name: "IY1", shape: Shape::Straight, arm_moves: true, estimation: false, variant: 0 },
    Scenario { name: "IY2", shape: Shape::Straight, arm_moves: true, estimation: false, variant: 1 },
    Scenario { name: "CY1", shape: Shape::Curve, arm_moves: true, estimation: false, variant: 0 },
];

/// Designed excitations beside the dissertation's tests (not among its
/// runs): ON1, a circle, and SN1, speed steps (see [`Shape`]); with no arm motion.
pub const EXCITATIONS: [Scenario; 2] = [
    Scenario { name: "ON1", shape: Shape::Circle, arm_moves: false, estimation: false, variant: 0 },
    Scenario { name: "SN1", shape: Shape::SpeedSteps, arm_moves: false, estimation: false, variant: 0 },
];

impl Scenario {
    /// The test's type: shape letter and arm letter (IN, CN, IY, CY, ON, SN).
    pub fn kind(&self) -> &'static str {
        match (self.shape, self.arm_moves) {
            (Shape::Straight, false) => "IN",
            (Shape::Straight, true) => "IY",
            (Shape::Curve, false) => "CN",
            (Shape::Curve, true) => "CY",
            (Shape::Circle, false) => "ON",
            (Shape::Circle, true) => "OY",
            (Shape::SpeedSteps, false) => "SN",
            (Shape::SpeedSteps, true) => "SY",
        }
    }
}

/// Time at speed on the circle of [`Shape::Circle`], s.
const CIRCLE_S: f64 = 1.5 * 2.0 * PI * CURVE_RADIUS / MAX_SPEED;
/// Set speeds and hold times of [`Shape::SpeedSteps`] (m/s, s).
const STEPS: [(f64, f64); 4] = [(0.3, 1.5), (1.0, 2.0), (0.5, 1.5), (1.0, 2.0)];
/// Ramp between speed steps, s.
const STEP_RAMP_S: f64 = 0.1;

/// Maximum set speed of the tests (section 3.5.2), m/s.
pub const MAX_SPEED: f64 = 1.0;
/// Radius of the curve (section 3.5.2), m.
pub const CURVE_RADIUS: f64 = 1.25;
/// Time at rest before the base starts, s.
pub const REST_S: f64 = 0.5;

/// Set velocity of a scenario at time t (piecewise linear).
pub fn set_velocity(s: &Scenario, t: f64) -> (f64, f64) {
    let ramp = |t: f64, t0: f64, dur: f64| ((t - t0) / dur).clamp(0.0, 1.0);
    let t = t - REST_S;
    match s.shape {
        Shape::Straight => {
            // (speed, ramp up, hold, ramp down): IN2 ends with an abrupt stop.
            let (v, up, hold, down) =
                [(1.0, 0.25, 3.0, 0.5), (0.8, 0.5, 3.5, 0.05), (1.0, 0.3, 3.2, 0.3)][s.variant % 3];
            let speed = v * (ramp(t, 0.0, up) - ramp(t, up + hold, down));
            // Small heading corrections of the planner in the third run.
            let omega = if s.variant % 3 == 2 && t > up && t < up + hold {
                0.1 * (2.0 * PI * (t - up) / hold).sin()
            } else {
                0.0
            };
            (speed, omega)
        }
        Shape::Curve => {
            let v = MAX_SPEED;
            let (up, straight1, down) = (0.3, 1.0, 0.4);
            let turn = FRAC_PI_2 * CURVE_RADIUS / v;
            let sign = if s.variant.is_multiple_of(2) { 1.0 } else { -1.0 };
            let t_turn = up + straight1;
            let end = t_turn + turn + 1.0;
            let speed = v * (ramp(t, 0.0, up) - ramp(t, end, down));
            let w = sign * v / CURVE_RADIUS * (ramp(t, t_turn - 0.1, 0.2) - ramp(t, t_turn + turn - 0.1, 0.2));
            (speed, w)
        }
        Shape::Circle => {
            let (up, down) = (1.0, 1.0);
            let level = ramp(t, 0.0, up) - ramp(t, up + CIRCLE_S, down);
            (MAX_SPEED * level, MAX_SPEED / CURVE_RADIUS * level)
        }
        Shape::SpeedSteps => {
            let mut speed = 0.0;
            let mut t0 = 0.0;
            for (v, hold) in STEPS {
                speed += (v - speed) * ramp(t, t0, STEP_RAMP_S);
                t0 += STEP_RAMP_S + hold;
            }
            (speed * (1.0 - ramp(t, t0, 0.5)), 0.0)
        }
    }
}

/// Duration of a scenario, s (rest, motion, 1 s at rest after).
pub fn duration(s: &Scenario) -> f64 {
    REST_S
        + match s.shape {
            Shape::Straight => [4.75, 4.05, 4.8][s.variant % 3],
            Shape::Curve => 0.3 + 1.0 + FRAC_PI_2 * CURVE_RADIUS / MAX_SPEED + 1.0 + 0.4,
            Shape::Circle => 1.0 + CIRCLE_S + 1.0,
            Shape::SpeedSteps => STEPS.iter().map(|(_, hold)| STEP_RAMP_S + hold).sum::<f64>() + 0.5,
        }
        + 1.0
}

/// Arm pose of the I/C-Y tests: the UR5e stretched out horizontally
/// (q₂ = q₃ = 0), overhanging the base, the first joint swinging ±90° with a
/// 5 s period once the base moves (peak 1.9 rad/s, 2.5 rad/s², inside the
/// UR's 180°/s). The amplitude fades in over the first second (smoothstep)
/// so the joint starts from rest without a velocity jump.
pub fn arm_pose(t: f64) -> [f64; 6] {
    let tau = t - REST_S;
    let u = tau.clamp(0.0, 1.0);
    let fade = u * u * (3.0 - 2.0 * u);
    let q1 = if tau > 0.0 { FRAC_PI_2 * fade * (2.0 * PI * tau / 5.0).sin() } else { 0.0 };
    [q1, 0.0, 0.0, -FRAC_PI_2, 0.0, 0.0]
}

/// A fault injected into the "real" robot for a time window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// A caster (0..4 = casters 1, 2, 5, 6) that drags with this rolling-resistance coefficient.
    DraggingCaster {
        /// Which caster.
        caster: usize,
        /// Rolling-resistance coefficient while the fault lasts.
        coefficient: f64,
    },
    /// A slippery floor: f and f_a scaled by this factor.
    SlipperyFloor {
        /// Scale of the friction coefficients.
        scale: f64,
    },
}

/// A fault and when it acts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// What happens.
    pub kind: FaultKind,
}

impl Fault {
    /// The parameters while the fault acts.
    pub fn apply(&self, params: &BaseParams) -> BaseParams {
        let mut p = params.clone();
        match self.kind {
            FaultKind::DraggingCaster { caster, coefficient } => {
                p.casters.rolling_resistance[caster.min(3)] = coefficient
            }
            FaultKind::SlipperyFloor { scale } => {
                p.friction.f *= scale;
                p.friction.f_a *= scale;
            }
        }
        p
    }
}

/// How runs are sampled and disturbed.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorOptions {
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Standard deviation of the position noise, m (Optitrack: 0.5 mm).
    pub position_noise_m: f64,
    /// Standard deviation of the heading noise, rad (0.5 mm over a 0.25 m marker base: 2 mrad).
    pub heading_noise_rad: f64,
    /// Motion-capture rate, Hz.
    pub rate_hz: f64,
    /// Integration step, s.
    pub dt: f64,
    /// Pose of the MiR frame in the motion-capture frame.
    pub mocap_from_mir: Isometry3<f64>,
}

impl Default for GeneratorOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            position_noise_m: 0.0005,
            heading_noise_rad: 0.002,
            rate_hz: 120.0,
            dt: 1e-3,
            mocap_from_mir: Isometry3::from_parts(
                Translation3::new(1.2, -0.8, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5),
            ),
        }
    }
}

/// Start pose (x, y, ψ) of each scenario in the MiR frame.
fn start_pose(index: usize) -> [f64; 3] {
    [0.3 * index as f64, -0.4 * index as f64, 0.2 * index as f64 - 0.5]
}

/// The inputs of a run as the model sees them: its set-velocity columns
/// and, if it has arm columns, the arm's load from them.
pub fn run_inputs(model: &BaseModel, run: &Run, arm: Option<(&Chain, &ArmInertials)>) -> Result<Inputs, DynError> {
    let velocity = VelocitySeries::new(run.t.clone(), run.v_set.clone(), run.omega_set.clone())?;
    let arm = match (&run.q, arm) {
        (Some(q), Some((chain, inertials))) => Some(ArmSeries::from_trajectory(model, chain, inertials, &run.t, q)?),
        _ => None,
    };
    Ok(Inputs { velocity, arm })
}

/// Simulates `scenario` on the "true" model and samples it like the motion
/// capture: noise-free when both noise levels are 0. The model starts at
/// rest at the scenario's start pose; `fault` swaps in faulty parameters
/// for its window.
pub fn generate_run(
    truth: &BaseParams,
    index: usize,
    scenario: &Scenario,
    arm: Option<(&Chain, &ArmInertials)>,
    opts: &GeneratorOptions,
    fault: Option<&Fault>,
) -> Result<Run, DynError> {
    let model = BaseModel::new(truth.clone())?;
    let n = (duration(scenario) * opts.rate_hz).round() as usize + 1;
    let t: Vec<f64> = (0..n).map(|k| k as f64 / opts.rate_hz).collect();
    let (v_set, omega_set): (Vec<f64>, Vec<f64>) = t.iter().map(|&ti| set_velocity(scenario, ti)).unzip();
    let q = if scenario.arm_moves && arm.is_some() {
        Some(t.iter().map(|&ti| arm_pose(ti).to_vec()).collect())
    } else {
        None
    };
    let mut run = Run {
        name: scenario.name.to_string(),
        t: t.clone(),
        v_set,
        omega_set,
        x: vec![0.0; n],
        y: vec![0.0; n],
        phi: vec![0.0; n],
        q,
    };
    let inputs = run_inputs(&model, &run, arm)?;
    let [x0, y0, psi0] = start_pose(index);
    let mut sim = Simulator::new(model.clone(), model.initial_state(x0, y0, psi0), 0.0);
    let faulty = fault.map(|f| BaseModel::new(f.apply(truth))).transpose()?;
    let dt = crate::sim::aligned_step(1.0 / opts.rate_hz, opts.dt);
    let steps_per_sample = (1.0 / (opts.rate_hz * dt)).round() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed.wrapping_mul(1000).wrapping_add(index as u64));
    let pos_noise = Normal::new(0.0, opts.position_noise_m.max(0.0)).map_err(|e| DynError::Input(e.to_string()))?;
    let head_noise = Normal::new(0.0, opts.heading_noise_rad.max(0.0)).map_err(|e| DynError::Input(e.to_string()))?;
    let yaw = crate::calibration::yaw_of(&opts.mocap_from_mir);
    for k in 0..n {
        if k > 0 {
            for _ in 0..steps_per_sample {
                if let (Some(f), Some(fm)) = (fault, &faulty) {
                    let in_window = sim.t >= f.start_s && sim.t < f.end_s;
                    sim.set_model(if in_window { fm.clone() } else { model.clone() });
                }
                sim.step(&inputs, dt);
            }
            if !sim.state.iter().all(|v| v.is_finite()) {
                return Err(DynError::Diverged { t: sim.t });
            }
        }
        let s = &sim.state;
        let p = opts.mocap_from_mir * Point3::new(s[0], s[1], 0.0);
        let noisy =
            |v: f64, d: &Normal<f64>, rng: &mut ChaCha8Rng| if d.std_dev() > 0.0 { v + d.sample(rng) } else { v };
        run.x[k] = noisy(p.x, &pos_noise, &mut rng);
        run.y[k] = noisy(p.y, &pos_noise, &mut rng);
        run.phi[k] = noisy(s[2] + yaw, &head_noise, &mut rng);
    }
    Ok(run)
}

/// The calibration points: the MiR driven to three points (A, B, C) of its
/// frame, measured by motion capture with the position noise.
pub fn calibration_points(opts: &GeneratorOptions) -> CalibrationPoints {
    let in_mir = vec![Point3::new(0.0, 0.0, 0.0), Point3::new(3.0, 0.0, 0.0), Point3::new(1.0, 2.0, 0.0)];
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed.wrapping_add(0xCA11));
    let noise = Normal::new(0.0, opts.position_noise_m.max(0.0)).expect("finite");
    let in_mocap = in_mir
        .iter()
        .map(|p| {
            let q = opts.mocap_from_mir * p;
            if opts.position_noise_m > 0.0 {
                Point3::new(q.x + noise.sample(&mut rng), q.y + noise.sample(&mut rng), q.z + noise.sample(&mut rng))
            } else {
                q
            }
        })
        .collect();
    CalibrationPoints { in_mir, in_mocap }
}

/// Table 3.6's identified values, the "true" robot of the synthetic runs.
pub const TABLE_3_6: [(ParamId, f64); 4] =
    [(ParamId::F, 0.48), (ParamId::FA, 0.50), (ParamId::CurrentKi, 5.5), (ParamId::RotorMass, 1.62)];

/// `params` with Table 3.6's values set.
pub fn with_table_3_6(params: &BaseParams) -> BaseParams {
    let mut p = params.clone();
    for (id, v) in TABLE_3_6 {
        p.set(id, v);
    }
    p
}

/// Synthetic runs as the identification sees them: each scenario (with the
/// index [`generate_run`] takes) simulated on `truth`, measured with
/// `opts`, mapped into the MiR frame by the noisy calibration points of
/// the same seed and prepared against `model` (the initial guess).
pub fn synthetic_runs(
    truth: &BaseParams,
    scenarios: &[(usize, Scenario)],
    arm: Option<(&Chain, &ArmInertials)>,
    opts: &GeneratorOptions,
    model: &BaseModel,
) -> Result<Vec<PreparedRun>, DynError> {
    let mir_from_mocap = calibration_points(opts).mir_from_mocap()?;
    scenarios
        .iter()
        .map(|(i, s)| {
            let run = generate_run(truth, *i, s, arm, opts, None)?;
            PreparedRun::new(model, run_in_mir_frame(&run, &mir_from_mocap), arm)
        })
        .collect()
}

/// The estimation runs IN1–IN3 with their indices.
pub fn estimation_scenarios() -> Vec<(usize, Scenario)> {
    SCENARIOS.iter().copied().enumerate().filter(|(_, s)| s.estimation).collect()
}

/// The designed excitations with their indices (after the dissertation's runs).
pub fn excitation_scenarios() -> Vec<(usize, Scenario)> {
    EXCITATIONS.iter().copied().enumerate().map(|(k, s)| (SCENARIOS.len() + k, s)).collect()
}
