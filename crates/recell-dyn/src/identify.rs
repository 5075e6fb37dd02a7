//! Parameter identification (section 3.5.3): bounded nonlinear least squares
//! over chosen parameters on several runs at once, with confidence from the
//! Jacobian of the residuals, and validation on held-back runs.
//!
//! Residuals: for every measured sample of every run, the model's pose
//! (simulated from the run's set velocities and arm joints, starting at the
//! run's measured initial pose) minus the measured one: x, y in m and the
//! heading in rad times a weight (m/rad). The solver is Levenberg–Marquardt
//! with Marquardt's diagonal scaling, parameters scaled by their initial
//! values, steps projected onto the bounds, and a forward-difference
//! Jacobian whose columns are simulated in parallel.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use recell_kin::Chain;
use recell_kin::rnea::ArmInertials;
use serde::Serialize;

use crate::DynError;
use crate::generate::run_inputs;
use crate::model::BaseModel;
use crate::params::{BaseParams, ParamId};
use crate::runs::Run;
use crate::sim::{Inputs, aligned_step, pose_at, simulate_poses};

/// A run ready for simulation: measured data in the MiR frame, its inputs
/// and its initial pose.
#[derive(Debug, Clone)]
pub struct PreparedRun {
    /// The run (poses in the MiR frame).
    pub run: Run,
    /// Inputs built from its columns.
    pub inputs: Inputs,
    /// Initial pose (x, y, ψ): the mean of the samples before the base is commanded to move.
    pub start: [f64; 3],
}

impl PreparedRun {
    /// Builds the inputs (the arm's load if the run has joint columns).
    pub fn new(model: &BaseModel, run: Run, arm: Option<(&Chain, &ArmInertials)>) -> Result<Self, DynError> {
        if run.q.is_some() && arm.is_none() {
            return Err(DynError::Input(format!("run {} has arm joints but no arm model was given", run.name)));
        }
        let inputs = run_inputs(model, &run, arm)?;
        let moving = run.v_set.iter().zip(&run.omega_set).position(|(v, w)| *v != 0.0 || *w != 0.0).unwrap_or(1);
        let rest = moving.clamp(1, 60);
        let mean = |v: &[f64]| v[..rest].iter().sum::<f64>() / rest as f64;
        // Headings averaged through sin/cos.
        let (s, c) = run.phi[..rest].iter().fold((0.0, 0.0), |(s, c), p| (s + p.sin(), c + p.cos()));
        let start = [mean(&run.x), mean(&run.y), s.atan2(c)];
        Ok(Self { run, inputs, start })
    }

    /// Simulates the run with `params` and returns the pose log (t, x, y, ψ) at every step.
    pub fn simulate(&self, params: &BaseParams, dt: f64) -> Result<Vec<[f64; 4]>, DynError> {
        let model = BaseModel::new(params.clone())?;
        let t0 = self.run.t[0];
        let state = model.initial_state(self.start[0], self.start[1], self.start[2]);
        // Steps that land on the (uniform) sample times.
        let interval = self.run.duration() / (self.run.t.len() - 1) as f64;
        let dt = aligned_step(interval, dt);
        simulate_poses(&model, &self.inputs, state, t0, dt, *self.run.t.last().expect("non-empty"))
    }

    /// Residuals (x, y, w·ψ per sample) of the run under `params`.
    pub fn residuals(&self, params: &BaseParams, dt: f64, heading_weight: f64) -> Result<Vec<f64>, DynError> {
        let log = self.simulate(params, dt)?;
        let mut r = Vec::with_capacity(3 * self.run.t.len());
        for k in 0..self.run.t.len() {
            let [x, y, psi] = pose_at(&log, self.run.t[k]);
            r.push(x - self.run.x[k]);
            r.push(y - self.run.y[k]);
            r.push(heading_weight * wrap(psi - self.run.phi[k]));
        }
        Ok(r)
    }

    /// Root-mean-square errors of x, y (m) and ψ (rad) under `params`.
    pub fn rmse(&self, params: &BaseParams, dt: f64) -> Result<RunRmse, DynError> {
        let r = self.residuals(params, dt, 1.0)?;
        let n = self.run.t.len() as f64;
        let rms = |k: usize| (r.iter().skip(k).step_by(3).map(|v| v * v).sum::<f64>() / n).sqrt();
        Ok(RunRmse { run: self.run.name.clone(), x_m: rms(0), y_m: rms(1), phi_rad: rms(2) })
    }
}

/// An angle wrapped to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    if w == -std::f64::consts::PI { std::f64::consts::PI } else { w }
}

/// RMSE of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRmse {
    /// Run name.
    pub run: String,
    /// RMSE of x, m.
    pub x_m: f64,
    /// RMSE of y, m.
    pub y_m: f64,
    /// RMSE of the heading, rad.
    pub phi_rad: f64,
}

/// Settings of the identification.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyOptions {
    /// Integration step, s.
    pub dt: f64,
    /// Weight of heading residuals, m/rad.
    pub heading_weight_m: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when a step changes no scaled parameter by more than this.
    pub step_tolerance: f64,
    /// Relative forward-difference step of the scaled parameters.
    pub fd_step: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self { dt: 1e-3, heading_weight_m: 1.0, max_iterations: 40, step_tolerance: 1e-9, fd_step: 1e-6 }
    }
}

/// One identified parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimated {
    /// Parameter name.
    pub name: String,
    /// Starting value.
    pub initial: f64,
    /// Identified value.
    pub value: f64,
    /// Standard error from s² (JᵀJ)⁻¹.
    pub std_error: f64,
    /// 95 % confidence interval (±1.96 standard errors).
    pub ci95: [f64; 2],
    /// Whether the value sits on a bound.
    pub at_bound: bool,
}

/// Result of an identification.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Parameters in the order asked for.
    pub params: Vec<Estimated>,
    /// ½‖r‖² at the start.
    pub cost_initial: f64,
    /// ½‖r‖² at the end.
    pub cost_final: f64,
    /// Iterations done.
    pub iterations: usize,
    /// Number of residuals.
    pub residuals: usize,
    /// Residual standard deviation s = sqrt(‖r‖²/(m − n)).
    pub residual_std: f64,
    /// Why it stopped.
    pub stop_reason: String,
    /// RMSE per estimation run at the identified values.
    pub fit: Vec<RunRmse>,
}

/// Parameters chosen for identification, with their bounds.
#[derive(Debug, Clone)]
pub struct Problem<'a> {
    /// All other parameters stay at these values.
    pub base: BaseParams,
    /// The parameters to identify.
    pub ids: Vec<ParamId>,
    /// Runs fitted together.
    pub runs: &'a [PreparedRun],
    /// Options.
    pub options: IdentifyOptions,
}

impl Problem<'_> {
    /// Parameter set with `values` for the chosen ids.
    pub fn with_values(&self, values: &[f64]) -> BaseParams {
        let mut p = self.base.clone();
        for (id, v) in self.ids.iter().zip(values) {
            p.set(*id, *v);
        }
        p
    }

    /// All residuals, runs in order, simulated in parallel.
    pub fn residuals(&self, values: &[f64]) -> Result<Vec<f64>, DynError> {
        let params = self.with_values(values);
        params.validate()?;
        let parts: Vec<Result<Vec<f64>, DynError>> = self
            .runs
            .par_iter()
            .map(|r| r.residuals(&params, self.options.dt, self.options.heading_weight_m))
            .collect();
        let mut out = Vec::new();
        for p in parts {
            out.extend(p?);
        }
        Ok(out)
    }
}

fn half_norm2(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

/// Jacobian of the residuals with respect to the scaled parameters.
fn jacobian(
    problem: &Problem,
    x: &[f64],
    scale: &[f64],
    lo: &[f64],
    hi: &[f64],
    r0: &[f64],
) -> Result<DMatrix<f64>, DynError> {
    let n = x.len();
    let h = problem.options.fd_step;
    let cols: Vec<Result<Vec<f64>, DynError>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut xp = x.to_vec();
            let step = if x[i] + h <= hi[i] { h } else { -h };
            xp[i] = (x[i] + step).clamp(lo[i], hi[i]);
            let values: Vec<f64> = xp.iter().zip(scale).map(|(a, s)| a * s).collect();
            let r = problem.residuals(&values)?;
            Ok(r.iter().zip(r0).map(|(a, b)| (a - b) / (xp[i] - x[i])).collect())
        })
        .collect();
    let m = r0.len();
    let mut j = DMatrix::zeros(m, n);
    for (i, col) in cols.into_iter().enumerate() {
        let col = col?;
        for (k, v) in col.into_iter().enumerate() {
            j[(k, i)] = v;
        }
    }
    Ok(j)
}

/// Bounded Levenberg–Marquardt from `initial` (one value per chosen id).
/// `progress(iteration, cost)` is called after every iteration.
pub fn identify(
    problem: &Problem,
    initial: &[f64],
    progress: &mut dyn FnMut(usize, f64),
) -> Result<Estimate, DynError> {
    let n = problem.ids.len();
    if n == 0 || initial.len() != n {
        return Err(DynError::Identify("choose at least one parameter and give one initial value each".into()));
    }
    if problem.runs.is_empty() {
        return Err(DynError::Identify("no runs to fit".into()));
    }
    let scale: Vec<f64> = initial.iter().map(|v| if v.abs() > 0.0 { v.abs() } else { 1.0 }).collect();
    let lo: Vec<f64> = problem.ids.iter().zip(&scale).map(|(id, s)| id.bounds().0 / s).collect();
    let hi: Vec<f64> = problem.ids.iter().zip(&scale).map(|(id, s)| id.bounds().1 / s).collect();
    let to_values = |x: &[f64]| -> Vec<f64> { x.iter().zip(&scale).map(|(a, s)| a * s).collect() };
    let mut x: Vec<f64> =
        initial.iter().zip(&scale).enumerate().map(|(i, (v, s))| (v / s).clamp(lo[i], hi[i])).collect();
    let mut r = problem.residuals(&to_values(&x))?;
    let m = r.len();
    if m <= n {
        return Err(DynError::Identify(format!("{m} residuals for {n} parameters")));
    }
    let cost_initial = half_norm2(&r);
    let mut cost = cost_initial;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut stop_reason = String::from("iteration limit");
    let mut j = jacobian(problem, &x, &scale, &lo, &hi, &r)?;
    while iterations < problem.options.max_iterations {
        iterations += 1;
        let rv = DVector::from_column_slice(&r);
        let jtj = j.transpose() * &j;
        let g = j.transpose() * rv;
        let mut accepted = false;
        let mut step_size = 0.0;
        while lambda < 1e12 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(delta) = a.cholesky().map(|c| c.solve(&(-&g))) else {
                lambda *= 4.0;
                continue;
            };
            let trial: Vec<f64> = (0..n).map(|i| (x[i] + delta[i]).clamp(lo[i], hi[i])).collect();
            let r_trial = match problem.residuals(&to_values(&trial)) {
                Ok(r) => r,
                Err(DynError::Diverged { .. }) => {
                    lambda *= 4.0;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let cost_trial = half_norm2(&r_trial);
            if cost_trial < cost {
                step_size = (0..n).map(|i| (trial[i] - x[i]).abs()).fold(0.0, f64::max);
                x = trial;
                r = r_trial;
                cost = cost_trial;
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                break;
            }
            lambda *= 4.0;
        }
        progress(iterations, cost);
        if !accepted {
            stop_reason = "no further decrease of the cost".into();
            break;
        }
        if step_size <= problem.options.step_tolerance * (1.0 + x.iter().fold(0.0_f64, |a, v| a.max(v.abs()))) {
            stop_reason = "step below tolerance".into();
            break;
        }
        if cost <= 1e-24 {
            stop_reason = "residuals vanish".into();
            break;
        }
        j = jacobian(problem, &x, &scale, &lo, &hi, &r)?;
    }
    // Confidence from the Jacobian at the solution.
    let j = jacobian(problem, &x, &scale, &lo, &hi, &r)?;
    let s2 = 2.0 * cost / (m - n) as f64;
    let cov = (j.transpose() * &j).try_inverse().unwrap_or_else(|| DMatrix::from_element(n, n, f64::INFINITY));
    let values = to_values(&x);
    let params = problem
        .ids
        .iter()
        .enumerate()
        .map(|(i, id)| {
            let std = scale[i] * (s2 * cov[(i, i)]).abs().sqrt();
            let (blo, bhi) = id.bounds();
            Estimated {
                name: id.name().to_string(),
                initial: initial[i],
                value: values[i],
                std_error: std,
                ci95: [values[i] - 1.96 * std, values[i] + 1.96 * std],
                at_bound: values[i] <= blo || values[i] >= bhi,
            }
        })
        .collect();
    let identified = problem.with_values(&values);
    let fit = problem.runs.iter().map(|r| r.rmse(&identified, problem.options.dt)).collect::<Result<_, _>>()?;
    Ok(Estimate {
        params,
        cost_initial,
        cost_final: cost,
        iterations,
        residuals: m,
        residual_std: s2.sqrt(),
        stop_reason,
        fit,
    })
}

/// RMSE of x, y, ψ of each held-back run under `params`, simulated in parallel.
pub fn validate(params: &BaseParams, runs: &[PreparedRun], dt: f64) -> Result<Vec<RunRmse>, DynError> {
    runs.par_iter().map(|r| r.rmse(params, dt)).collect()
}
