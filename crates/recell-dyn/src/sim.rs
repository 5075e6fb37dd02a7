//! Inputs over time, the fixed-step integrator and whole-run simulation.
//!
//! Integrator choice: classical RK4 at a fixed step (default 1 ms). The two
//! stiff parts of the model — the current loop (time constant ≈ 0.14 ms)
//! and the caster swivel (mode above 1 kHz) — are reduced analytically to
//! their quasi-static limits in [`crate::model`]; what remains has its
//! fastest modes in the velocity loop and the tyre slip near standstill
//! (a few hundred per second), well inside RK4's stability region at 1 ms.
//! [`step_error`] checks a step size against half of it.

use nalgebra::Vector3;
use recell_kin::rnea::{ArmInertials, BaseMotion, RneaData, rnea};
use recell_kin::{Chain, MAX_DOF};

use crate::DynError;
use recell_core::planar::PlanarTwist;

use crate::model::{ArmLoad, BaseModel, Diagnostics, STATE_LEN, State, idx};

/// Index of the sample interval holding `t` and the interpolation weight.
fn locate(times: &[f64], t: f64) -> (usize, f64) {
    let n = times.len();
    if n < 2 || t <= times[0] {
        return (0, 0.0);
    }
    if t >= times[n - 1] {
        return (n - 2, 1.0);
    }
    let i = times.partition_point(|&x| x <= t) - 1;
    let span = times[i + 1] - times[i];
    (i, if span > 0.0 { (t - times[i]) / span } else { 0.0 })
}

/// Set velocities over time, linearly interpolated, held at the ends.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocitySeries {
    /// Sample times, s, strictly increasing.
    pub t: Vec<f64>,
    /// Set forward speed, m/s.
    pub v: Vec<f64>,
    /// Set yaw rate, rad/s.
    pub omega: Vec<f64>,
}

impl VelocitySeries {
    /// Checks lengths and ordering.
    pub fn new(t: Vec<f64>, v: Vec<f64>, omega: Vec<f64>) -> Result<Self, DynError> {
        if t.is_empty() || t.len() != v.len() || t.len() != omega.len() {
            return Err(DynError::Input("velocity series: columns must be non-empty and of equal length".into()));
        }
        if t.windows(2).any(|w| w[1] <= w[0]) {
            return Err(DynError::Input("velocity series: times must increase strictly".into()));
        }
        Ok(Self { t, v, omega })
    }

    /// The set velocity at time `t`.
    pub fn at(&self, t: f64) -> PlanarTwist {
        if self.t.len() == 1 {
            return PlanarTwist { v_m_s: self.v[0], omega_rad_s: self.omega[0] };
        }
        let (i, s) = locate(&self.t, t);
        PlanarTwist {
            v_m_s: self.v[i] + (self.v[i + 1] - self.v[i]) * s,
            omega_rad_s: self.omega[i] + (self.omega[i + 1] - self.omega[i]) * s,
        }
    }

    /// Last sample time.
    pub fn end(&self) -> f64 {
        *self.t.last().expect("non-empty")
    }
}

/// The arm's load on the base over time, from a joint trajectory through
/// RNEA, linearly interpolated between the trajectory's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSeries {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Load at each sample.
    pub loads: Vec<ArmLoad>,
    /// First joint angle at each sample, rad (for plots).
    pub q1: Vec<f64>,
}

impl ArmSeries {
    /// Loads from a joint trajectory `q[k]` at times `t[k]`: velocities and
    /// accelerations by central differences (one-sided at the ends), RNEA
    /// with the base held still and gravity along −z, the wrench moved into
    /// the base's body axes at the mount point (the arm base frame is
    /// parallel to the body frame), and the arm's centre of mass and yaw
    /// inertia about G.
    pub fn from_trajectory(
        model: &BaseModel,
        chain: &Chain,
        inertials: &ArmInertials,
        t: &[f64],
        q: &[Vec<f64>],
    ) -> Result<Self, DynError> {
        let n = t.len();
        let dof = chain.dof();
        if n < 3 || q.len() != n {
            return Err(DynError::Input("arm trajectory: need at least 3 samples".into()));
        }
        if let Some(k) = q.iter().position(|row| row.len() != dof) {
            return Err(DynError::Input(format!(
                "arm trajectory: sample {} has {} joints, expected {dof}",
                k + 1,
                q[k].len()
            )));
        }
        if t.windows(2).any(|w| w[1] <= w[0]) {
            return Err(DynError::Input("arm trajectory: times must increase strictly".into()));
        }
        let mount = &model.params().mount;
        let tx = Vector3::new(mount.x_m, mount.y_m, mount.height_m);
        let mut data = RneaData::new(chain);
        let mut loads = Vec::with_capacity(n);
        let mut qd = [0.0; MAX_DOF];
        let mut qdd = [0.0; MAX_DOF];
        for k in 0..n {
            let (a, b) = if k == 0 {
                (0, 1)
            } else if k == n - 1 {
                (n - 2, n - 1)
            } else {
                (k - 1, k + 1)
            };
            let (c0, c1, c2) = if k == 0 {
                (0, 1, 2)
            } else if k == n - 1 {
                (n - 3, n - 2, n - 1)
            } else {
                (k - 1, k, k + 1)
            };
            let (h1, h2) = (t[c1] - t[c0], t[c2] - t[c1]);
            for j in 0..dof {
                qd[j] = (q[b][j] - q[a][j]) / (t[b] - t[a]);
                let slope1 = (q[c1][j] - q[c0][j]) / h1;
                let slope2 = (q[c2][j] - q[c1][j]) / h2;
                qdd[j] = 2.0 * (slope2 - slope1) / (h1 + h2);
            }
            rnea(chain, inertials, &mut data, &q[k], &qd[..dof], &qdd[..dof], &BaseMotion::default())
                .map_err(|e| DynError::Input(format!("arm trajectory sample {}: {e}", k + 1)))?;
            let mut yaw = 0.0;
            for i in 0..chain.joint_count() {
                let c = data.link_com_in_base(i) + tx;
                yaw += data.link_inertia_in_base(i)[(2, 2)] + inertials.links[i].mass * (c.x * c.x + c.y * c.y);
            }
            // RNEA's torque is about the arm base origin, which is T.
            loads.push(ArmLoad {
                force_n: data.wrench_on_base.force,
                torque_nm: data.wrench_on_base.torque,
                mass_kg: inertials.total_mass(),
                com_m: data.arm_com_in_base + tx,
                yaw_inertia_kgm2: yaw,
            });
        }
        Ok(Self { t: t.to_vec(), loads, q1: q.iter().map(|r| r[0]).collect() })
    }

    /// The load at time `t`.
    pub fn at(&self, t: f64) -> ArmLoad {
        let (i, s) = locate(&self.t, t);
        self.loads[i].lerp(&self.loads[i + 1], s)
    }

    /// First joint angle at time `t`.
    pub fn q1_at(&self, t: f64) -> f64 {
        let (i, s) = locate(&self.t, t);
        self.q1[i] + (self.q1[i + 1] - self.q1[i]) * s
    }
}

/// Everything that drives a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// Set velocities.
    pub velocity: VelocitySeries,
    /// The arm, if one is mounted and moving.
    pub arm: Option<ArmSeries>,
}

impl Inputs {
    /// Set velocity and arm load at `t`.
    #[inline]
    pub fn sample(&self, t: f64) -> (PlanarTwist, ArmLoad) {
        (self.velocity.at(t), self.arm.as_ref().map_or(ArmLoad::NONE, |a| a.at(t)))
    }
}

/// The base as a stepped simulation: model, state, time.
#[derive(Debug, Clone)]
pub struct Simulator {
    model: BaseModel,
    /// Current state.
    pub state: State,
    /// Current time, s.
    pub t: f64,
    diag: Diagnostics,
}

impl Simulator {
    /// A simulation starting at `state` at time `t`.
    pub fn new(model: BaseModel, state: State, t: f64) -> Self {
        Self { model, state, t, diag: Diagnostics::default() }
    }

    /// The model.
    pub fn model(&self) -> &BaseModel {
        &self.model
    }

    /// Replaces the model (e.g. to inject a fault mid-run); the state carries over.
    pub fn set_model(&mut self, model: BaseModel) {
        self.model = model;
    }

    /// One RK4 step of `dt` seconds. Allocates nothing.
    pub fn step(&mut self, inputs: &Inputs, dt: f64) {
        let m = &self.model;
        let d = &mut self.diag;
        let t = self.t;
        let x = self.state;
        let (s0, a0) = inputs.sample(t);
        let (s1, a1) = inputs.sample(t + 0.5 * dt);
        let (s2, a2) = inputs.sample(t + dt);
        let k1 = m.derivative(&x, s0, &a0, d);
        let k2 = m.derivative(&(x + k1 * (0.5 * dt)), s1, &a1, d);
        let k3 = m.derivative(&(x + k2 * (0.5 * dt)), s1, &a1, d);
        let k4 = m.derivative(&(x + k3 * dt), s2, &a2, d);
        self.state = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        self.t = t + dt;
    }

    /// Diagnostics (loads, slips, currents) at the current state.
    pub fn diagnostics(&mut self, inputs: &Inputs) -> Diagnostics {
        let (s, a) = inputs.sample(self.t);
        let mut diag = Diagnostics::default();
        self.model.derivative(&self.state, s, &a, &mut diag);
        diag
    }
}

/// One logged sample of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// State at `t`.
    pub state: [f64; STATE_LEN],
    /// Diagnostics at `t`.
    pub diag: Diagnostics,
    /// Set velocity at `t`.
    pub set: PlanarTwist,
    /// First arm joint at `t`, rad (0 without an arm).
    pub arm_q1: f64,
}

impl Sample {
    /// Column names of [`Sample::row`].
    pub const COLUMNS: [&'static str; 43] = [
        "t",
        "x",
        "y",
        "psi",
        "u",
        "v",
        "r",
        "wheel_l",
        "wheel_r",
        "current_l",
        "current_r",
        "voltage_l",
        "voltage_r",
        "slip_ratio_l",
        "slip_ratio_r",
        "alpha_1",
        "alpha_2",
        "alpha_3",
        "alpha_4",
        "alpha_5",
        "alpha_6",
        "normal_1",
        "normal_2",
        "normal_3",
        "normal_4",
        "normal_5",
        "normal_6",
        "delta_1",
        "delta_2",
        "delta_5",
        "delta_6",
        "v_set",
        "omega_set",
        "arm_q1",
        "ax",
        "ay",
        "yaw_accel",
        "vel_int_l",
        "vel_int_r",
        "cur_int_l",
        "cur_int_r",
        "drive_force_l",
        "drive_force_r",
    ];

    /// The sample as numbers in the order of [`Sample::COLUMNS`].
    pub fn row(&self) -> Vec<f64> {
        let s = &self.state;
        let d = &self.diag;
        let mut r = vec![self.t, s[idx::X], s[idx::Y], s[idx::PSI], s[idx::U], s[idx::V], s[idx::R]];
        r.extend([s[idx::WHEEL[0]], s[idx::WHEEL[1]]]);
        r.extend(d.current_a);
        r.extend(d.voltage_v);
        r.extend(d.slip_ratio);
        r.extend(d.slip_angle);
        r.extend(d.normal_n);
        r.extend(idx::CASTER.map(|i| s[i]));
        r.extend([self.set.v_m_s, self.set.omega_rad_s, self.arm_q1]);
        r.extend(d.accel);
        r.extend(idx::VEL_INT.map(|i| s[i]));
        r.extend(idx::CUR_INT.map(|i| s[i]));
        r.extend(d.drive_force_n);
        r
    }
}

/// Options of a simulated run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Integration step, s.
    pub dt: f64,
    /// Log every this many steps.
    pub log_every: usize,
    /// End time, s.
    pub t_end: f64,
}

/// Simulates from `state0` at `t0` to `opts.t_end`, logging every
/// `opts.log_every` steps (and the first and last state).
pub fn simulate(
    model: &BaseModel,
    inputs: &Inputs,
    state0: State,
    t0: f64,
    opts: RunOptions,
) -> Result<Vec<Sample>, DynError> {
    if !(opts.dt > 0.0 && opts.dt.is_finite()) || opts.log_every == 0 || opts.t_end.is_nan() || opts.t_end < t0 {
        return Err(DynError::Input(format!(
            "bad run options: dt {} s, log every {}, end {} s",
            opts.dt, opts.log_every, opts.t_end
        )));
    }
    let steps = ((opts.t_end - t0) / opts.dt).round() as usize;
    let mut sim = Simulator::new(model.clone(), state0, t0);
    let mut out = Vec::with_capacity(steps / opts.log_every + 2);
    let log = |sim: &mut Simulator, out: &mut Vec<Sample>| {
        let diag = sim.diagnostics(inputs);
        out.push(Sample {
            t: sim.t,
            state: sim.state.into(),
            diag,
            set: inputs.velocity.at(sim.t),
            arm_q1: inputs.arm.as_ref().map_or(0.0, |a| a.q1_at(sim.t)),
        });
    };
    log(&mut sim, &mut out);
    for k in 1..=steps {
        sim.step(inputs, opts.dt);
        if !sim.state.iter().all(|v| v.is_finite()) {
            return Err(DynError::Diverged { t: sim.t });
        }
        if k % opts.log_every == 0 || k == steps {
            log(&mut sim, &mut out);
        }
    }
    Ok(out)
}

/// Poses only (t, x, y, ψ) at every step: the fast path identification uses.
pub fn simulate_poses(
    model: &BaseModel,
    inputs: &Inputs,
    state0: State,
    t0: f64,
    dt: f64,
    t_end: f64,
) -> Result<Vec<[f64; 4]>, DynError> {
    let steps = ((t_end - t0) / dt).round() as usize;
    let mut sim = Simulator::new(model.clone(), state0, t0);
    let mut out = Vec::with_capacity(steps + 1);
    out.push([t0, state0[idx::X], state0[idx::Y], state0[idx::PSI]]);
    for _ in 0..steps {
        sim.step(inputs, dt);
        let s = &sim.state;
        if !s.iter().all(|v| v.is_finite()) {
            return Err(DynError::Diverged { t: sim.t });
        }
        out.push([sim.t, s[idx::X], s[idx::Y], s[idx::PSI]]);
    }
    Ok(out)
}

/// The largest step not above `dt` that divides the sample interval
/// `interval` into whole steps, so simulated steps land on the samples.
pub fn aligned_step(interval: f64, dt: f64) -> f64 {
    interval / (interval / dt - 1e-9).ceil().max(1.0)
}

/// Pose (x, y, ψ) interpolated linearly in a pose log at time `t`.
pub fn pose_at(log: &[[f64; 4]], t: f64) -> [f64; 3] {
    let n = log.len();
    if n == 1 || t <= log[0][0] {
        return [log[0][1], log[0][2], log[0][3]];
    }
    if t >= log[n - 1][0] {
        return [log[n - 1][1], log[n - 1][2], log[n - 1][3]];
    }
    let i = log.partition_point(|p| p[0] <= t) - 1;
    let s = (t - log[i][0]) / (log[i + 1][0] - log[i][0]);
    std::array::from_fn(|k| log[i][k + 1] + (log[i + 1][k + 1] - log[i][k + 1]) * s)
}

/// The result of checking a step size against half of it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepError {
    /// Step checked, s.
    pub dt: f64,
    /// Largest position difference between the runs at dt and dt/2, m.
    pub max_position_m: f64,
    /// Largest heading difference, rad.
    pub max_heading_rad: f64,
    /// Largest wheel-speed difference, rad/s.
    pub max_wheel_speed_rad_s: f64,
}

/// Runs the same simulation at `dt` and `dt/2` and compares them at the
/// common steps: an estimate of the integration error at `dt` (RK4's error
/// at dt is about 16/15 of this difference).
pub fn step_error(
    model: &BaseModel,
    inputs: &Inputs,
    state0: State,
    t0: f64,
    dt: f64,
    t_end: f64,
) -> Result<StepError, DynError> {
    let coarse = simulate(model, inputs, state0, t0, RunOptions { dt, log_every: 1, t_end })?;
    let fine = simulate(model, inputs, state0, t0, RunOptions { dt: 0.5 * dt, log_every: 2, t_end })?;
    let mut e = StepError { dt, max_position_m: 0.0, max_heading_rad: 0.0, max_wheel_speed_rad_s: 0.0 };
    for (a, b) in coarse.iter().zip(&fine) {
        let (sa, sb) = (&a.state, &b.state);
        e.max_position_m = e.max_position_m.max((sa[idx::X] - sb[idx::X]).hypot(sa[idx::Y] - sb[idx::Y]));
        e.max_heading_rad = e.max_heading_rad.max((sa[idx::PSI] - sb[idx::PSI]).abs());
        for k in idx::WHEEL {
            e.max_wheel_speed_rad_s = e.max_wheel_speed_rad_s.max((sa[k] - sb[k]).abs());
        }
    }
    Ok(e)
}
