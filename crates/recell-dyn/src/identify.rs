//! Parameter identification (section 3.5.3): bounded nonlinear least squares
//! over chosen parameters on several runs at once, from several starts, with
//! block-robust intervals and an identifiability analysis
//! ([`crate::uncertainty`]), and validation on held-back runs.
//!
//! Residuals: for every measured sample of every run, the model's pose
//! (simulated from the run's set velocities and arm joints) minus the
//! measured one: x, y in m and the heading in rad times a weight (m/rad).
//! Each run's start pose is fitted with the parameters (by default; see
//! [`PreparedRun::aligned_residuals`]). The solver is Levenberg–Marquardt
//! with Marquardt's diagonal scaling, parameters scaled by their initial
//! values, steps projected onto the bounds, and a forward-difference
//! Jacobian whose columns are simulated in parallel; it runs from the
//! initial guess and from points drawn around it, keeps the lowest cost and
//! says where the other starts ended.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use recell_core::planar::wrap_angle;
use recell_kin::Chain;
use recell_kin::rnea::ArmInertials;
use serde::Serialize;

use crate::DynError;
use crate::generate::run_inputs;
use crate::model::BaseModel;
use crate::params::{BaseParams, ParamId};
use crate::runs::Run;
use crate::sim::{Inputs, aligned_step, pose_at, simulate_poses};
use crate::uncertainty::{Identifiability, RobustCovariance, chi2_95, finite_sqrt, residual_blocks, student_t_975};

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
            r.push(heading_weight * wrap_angle(psi - self.run.phi[k]));
        }
        Ok(r)
    }

    /// Residuals with the run's start pose fitted: the simulated poses are
    /// moved rigidly in the plane (a turn about the start point and a shift)
    /// to best match the measured ones before the residuals are taken.
    ///
    /// The base's dynamics do not depend on where on the flat floor it
    /// starts or which way it faces (forces, loads and the arm's wrench are
    /// all in the body frame), so the trajectory from another start pose is
    /// this one moved rigidly: the start pose becomes three nuisance
    /// parameters per run solved in closed form, without simulating again.
    /// Without this, the error of the start pose taken from the samples at
    /// rest stays in every residual of the run, correlated over the whole
    /// run, and biases the other parameters.
    pub fn aligned_residuals(&self, params: &BaseParams, dt: f64, heading_weight: f64) -> Result<Vec<f64>, DynError> {
        let log = self.simulate(params, dt)?;
        let mut poses: Vec<[f64; 3]> = self.run.t.iter().map(|&t| pose_at(&log, t)).collect();
        align_rigidly(&mut poses, &self.run, [self.start[0], self.start[1]], heading_weight);
        let mut r = Vec::with_capacity(3 * poses.len());
        for (k, [x, y, psi]) in poses.into_iter().enumerate() {
            r.push(x - self.run.x[k]);
            r.push(y - self.run.y[k]);
            r.push(heading_weight * wrap_angle(psi - self.run.phi[k]));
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

/// Moves `poses` rigidly (a turn about `pivot`, then a shift) to minimise
/// the squared x, y and weighted heading residuals against the run's
/// measurements: Gauss–Newton on the three unknowns, exact after a few
/// iterations since the residuals are linear in the shift and nearly so in
/// the small turn.
fn align_rigidly(poses: &mut [[f64; 3]], run: &Run, pivot: [f64; 2], heading_weight: f64) {
    for _ in 0..3 {
        let mut a = Matrix3::zeros();
        let mut b = Vector3::zeros();
        for (k, p) in poses.iter().enumerate() {
            let (qx, qy) = (p[0] - pivot[0], p[1] - pivot[1]);
            let res = [p[0] - run.x[k], p[1] - run.y[k], heading_weight * wrap_angle(p[2] - run.phi[k])];
            let rows =
                [Vector3::new(1.0, 0.0, -qy), Vector3::new(0.0, 1.0, qx), Vector3::new(0.0, 0.0, heading_weight)];
            for (row, r) in rows.iter().zip(res) {
                a += row * row.transpose();
                b += row * r;
            }
        }
        let Some(delta) = a.lu().solve(&(-b)) else { return };
        let (s, c) = delta[2].sin_cos();
        for p in poses.iter_mut() {
            let (qx, qy) = (p[0] - pivot[0], p[1] - pivot[1]);
            p[0] = pivot[0] + c * qx - s * qy + delta[0];
            p[1] = pivot[1] + s * qx + c * qy + delta[1];
            p[2] += delta[2];
        }
        if delta.norm() < 1e-15 {
            return;
        }
    }
}

/// The measurement noise of the runs, (x m, y m, heading rad), without a
/// model: the median absolute second difference of consecutive samples
/// over 0.6745 √6 (for white noise on a path smooth at the sampling rate,
/// the second difference has the standard deviation √6 σ; the median
/// ignores the few samples of abrupt accelerations).
pub fn measurement_noise(runs: &[PreparedRun]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (c, slot) in out.iter_mut().enumerate() {
        let mut d: Vec<f64> = runs
            .iter()
            .flat_map(|r| {
                let v = match c {
                    0 => &r.run.x,
                    1 => &r.run.y,
                    _ => &r.run.phi,
                };
                v.windows(3)
                    .map(|w| if c == 2 { wrap_angle(w[2] - 2.0 * w[1] + w[0]) } else { w[2] - 2.0 * w[1] + w[0] }.abs())
            })
            .collect();
        if d.is_empty() {
            continue;
        }
        let mid = d.len() / 2;
        d.select_nth_unstable_by(mid, f64::total_cmp);
        *slot = d[mid] / (0.674_489_75 * 6.0_f64.sqrt());
    }
    out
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
    /// Weight of heading residuals, m/rad; `None`: the ratio of the
    /// measured position noise to the measured heading noise
    /// ([`measurement_noise`]), so that every residual counts by its
    /// precision.
    pub heading_weight_m: Option<f64>,
    /// Iteration limit of each start.
    pub max_iterations: usize,
    /// Stop when a step changes no scaled parameter by more than this.
    pub step_tolerance: f64,
    /// Stop when an iteration lowers the cost by less than this fraction.
    pub cost_tolerance: f64,
    /// Relative forward-difference step of the parameters (the
    /// Levenberg–Marquardt steps).
    pub fd_step: f64,
    /// Relative central-difference step of the Jacobian behind the
    /// intervals and the identifiability analysis. Larger than `fd_step` on
    /// purpose: the simulation has discrete events (current and voltage
    /// limits, anti-windup switches) whose timing moves with the
    /// parameters, and a tiny step that moves one across a time step sees
    /// its jump as a huge slope, which collapses an interval; at 0.1 % of
    /// the value the slope is that of the cost at the scale of the
    /// uncertainty.
    pub interval_fd_step: f64,
    /// Fit each run's start pose (three nuisance parameters per run, see
    /// [`PreparedRun::aligned_residuals`]) instead of taking it from the
    /// samples at rest.
    pub fit_start_pose: bool,
    /// Number of Levenberg–Marquardt starts: the initial guess and
    /// `starts − 1` points drawn around it.
    pub starts: usize,
    /// Half-width of the box the other starts are drawn from, relative to
    /// the initial guess (0.4 = ±40 %), clipped to the bounds.
    pub start_spread: f64,
    /// Seed of the other starts.
    pub seed: u64,
    /// Length of the time windows the residuals are grouped into for the
    /// block-robust covariance, s.
    pub block_s: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            heading_weight_m: None,
            max_iterations: 40,
            step_tolerance: 1e-9,
            cost_tolerance: 1e-10,
            fd_step: 1e-4,
            interval_fd_step: 1e-3,
            fit_start_pose: true,
            starts: 4,
            start_spread: 0.4,
            seed: 1,
            block_s: 0.5,
        }
    }
}

/// How well the runs determine one parameter, from its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Determination {
    /// Half-width at most [`WELL_DETERMINED`] of the value.
    Well,
    /// Half-width up to [`NOT_DETERMINED`] of the value.
    Poorly,
    /// Wider, or the interval reaches a bound.
    Not,
}

/// Largest relative 95 % half-width of a well-determined parameter.
pub const WELL_DETERMINED: f64 = 0.1;
/// Relative 95 % half-width above which a parameter counts as not determined.
pub const NOT_DETERMINED: f64 = 0.5;

impl Determination {
    /// Classifies a relative half-width; `reaches_bound` forces [`Determination::Not`].
    pub fn of(relative_half_width: f64, reaches_bound: bool) -> Self {
        if reaches_bound || relative_half_width.is_nan() || relative_half_width > NOT_DETERMINED {
            Self::Not
        } else if relative_half_width <= WELL_DETERMINED {
            Self::Well
        } else {
            Self::Poorly
        }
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
    /// Block-robust standard error (see [`crate::uncertainty`]).
    pub std_error: f64,
    /// Standard error s² (JᵀJ)⁻¹ that assumes independent residuals, for comparison.
    pub std_error_white: f64,
    /// 95 % interval: value ± t(0.975, blocks − 1) robust standard errors.
    pub ci95: [f64; 2],
    /// Whether the value sits on a bound.
    pub at_bound: bool,
    /// Whether the interval reaches past a bound.
    pub interval_reaches_bound: bool,
    /// How well the runs determine it.
    pub determined: Determination,
}

/// Where one Levenberg–Marquardt start ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StartResult {
    /// Starting values, in the order of the parameters.
    pub initial: Vec<f64>,
    /// Final values (empty if the start failed).
    pub values: Vec<f64>,
    /// Final ½‖r‖².
    pub cost: f64,
    /// Iterations done.
    pub iterations: usize,
    /// Why it stopped.
    pub stop_reason: String,
    /// `best`, `same minimum` (every value inside the best's 95 % interval),
    /// `local minimum` (a significantly higher cost), `same cost, other
    /// values` (a flat direction), or `failed: …`.
    pub verdict: String,
}

/// Result of an identification.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Parameters in the order asked for.
    pub params: Vec<Estimated>,
    /// How the intervals were made.
    pub interval_method: String,
    /// Number of residual blocks behind the intervals.
    pub blocks: usize,
    /// ½‖r‖² at the initial guess.
    pub cost_initial: f64,
    /// ½‖r‖² at the end.
    pub cost_final: f64,
    /// Iterations of the best start.
    pub iterations: usize,
    /// Number of residuals.
    pub residuals: usize,
    /// Number of nuisance parameters fitted besides (3 per run with the start pose fitted).
    pub nuisance: usize,
    /// Residual standard deviation s = sqrt(‖r‖²/(m − n − nuisance)).
    pub residual_std: f64,
    /// Measured noise of the runs (x m, y m, heading rad), see [`measurement_noise`].
    pub measurement_noise: [f64; 3],
    /// Weight of the heading residuals used, m/rad.
    pub heading_weight_m: f64,
    /// Why the best start stopped.
    pub stop_reason: String,
    /// Every start, the best first.
    pub starts: Vec<StartResult>,
    /// Whether every start that did not fail reached the best's minimum.
    pub starts_agree: bool,
    /// Correlations, Fisher information, weak directions and warnings.
    pub identifiability: Identifiability,
    /// RMSE per estimation run at the identified values.
    pub fit: Vec<RunRmse>,
}

impl Estimate {
    /// The identified values in the order of the parameters.
    pub fn values(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.value).collect()
    }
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
        let (dt, w) = (self.options.dt, self.heading_weight());
        let parts: Vec<Result<Vec<f64>, DynError>> = self
            .runs
            .par_iter()
            .map(|r| {
                if self.options.fit_start_pose {
                    r.aligned_residuals(&params, dt, w)
                } else {
                    r.residuals(&params, dt, w)
                }
            })
            .collect();
        let mut out = Vec::new();
        for p in parts {
            out.extend(p?);
        }
        Ok(out)
    }

    /// The heading weight in use, m/rad.
    pub fn heading_weight(&self) -> f64 {
        self.options.heading_weight_m.unwrap_or_else(|| {
            let noise = measurement_noise(self.runs);
            let position = (0.5 * (noise[0].powi(2) + noise[1].powi(2))).sqrt();
            if position > 0.0 && noise[2] > 0.0 { (position / noise[2]).clamp(1e-3, 1e3) } else { 1.0 }
        })
    }

    /// Nuisance parameters fitted besides the chosen ones.
    pub fn nuisance(&self) -> usize {
        if self.options.fit_start_pose { 3 * self.runs.len() } else { 0 }
    }

    /// Jacobian of the residuals with respect to the parameters' values
    /// (forward differences, columns in parallel) at `values`, whose
    /// residuals are `r0`.
    pub fn jacobian(&self, values: &[f64], r0: &[f64]) -> Result<DMatrix<f64>, DynError> {
        let n = values.len();
        let h = self.options.fd_step;
        let cols: Vec<Result<Vec<f64>, DynError>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let (lo, hi) = self.ids[i].bounds();
                let step = h * values[i].abs().max(1e-3);
                let mut v = values.to_vec();
                v[i] = if values[i] + step <= hi { values[i] + step } else { (values[i] - step).max(lo) };
                let taken = v[i] - values[i];
                let r = self.residuals(&v)?;
                Ok(r.iter().zip(r0).map(|(a, b)| (a - b) / taken).collect())
            })
            .collect();
        let mut j = DMatrix::zeros(r0.len(), n);
        for (i, col) in cols.into_iter().enumerate() {
            j.set_column(i, &DVector::from_vec(col?));
        }
        Ok(j)
    }

    /// Jacobian of the residuals with respect to the parameters' values by
    /// central differences of relative step `step` (kept inside the bounds).
    pub fn central_jacobian(&self, values: &[f64], step: f64) -> Result<DMatrix<f64>, DynError> {
        let n = values.len();
        let cols: Vec<Result<Vec<f64>, DynError>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let (lo, hi) = self.ids[i].bounds();
                let h = step * values[i].abs().max(1e-3);
                let (mut up, mut down) = (values.to_vec(), values.to_vec());
                up[i] = (values[i] + h).min(hi);
                down[i] = (values[i] - h).max(lo);
                let span = up[i] - down[i];
                let (ru, rd) = (self.residuals(&up)?, self.residuals(&down)?);
                Ok(ru.iter().zip(&rd).map(|(a, b)| (a - b) / span).collect())
            })
            .collect();
        let mut j = DMatrix::zeros(0, n);
        for (i, col) in cols.into_iter().enumerate() {
            let col = col?;
            if i == 0 {
                j = DMatrix::zeros(col.len(), n);
            }
            j.set_column(i, &DVector::from_vec(col));
        }
        Ok(j)
    }
}

fn half_norm2(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

/// Where one Levenberg–Marquardt run ended.
struct LmFit {
    values: Vec<f64>,
    cost: f64,
    iterations: usize,
    stop_reason: String,
}

/// Bounded Levenberg–Marquardt from `initial`, parameters scaled by `scale`.
fn levenberg_marquardt(
    problem: &Problem,
    initial: &[f64],
    scale: &[f64],
    progress: &dyn Fn(usize, f64),
) -> Result<LmFit, DynError> {
    let n = initial.len();
    let lo: Vec<f64> = problem.ids.iter().zip(scale).map(|(id, s)| id.bounds().0 / s).collect();
    let hi: Vec<f64> = problem.ids.iter().zip(scale).map(|(id, s)| id.bounds().1 / s).collect();
    let to_values = |x: &[f64]| -> Vec<f64> { x.iter().zip(scale).map(|(a, s)| a * s).collect() };
    let mut x: Vec<f64> =
        initial.iter().zip(scale).enumerate().map(|(i, (v, s))| (v / s).clamp(lo[i], hi[i])).collect();
    let mut r = problem.residuals(&to_values(&x))?;
    let mut cost = half_norm2(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut stop_reason = String::from("iteration limit");
    while iterations < problem.options.max_iterations {
        iterations += 1;
        // Jacobian in the scaled parameters.
        let mut j = problem.jacobian(&to_values(&x), &r)?;
        for (i, s) in scale.iter().enumerate() {
            j.column_mut(i).scale_mut(*s);
        }
        let jtj = j.transpose() * &j;
        let g = j.transpose() * DVector::from_column_slice(&r);
        let mut accepted = false;
        let mut step_size = 0.0;
        let mut decrease = 0.0;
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
                decrease = (cost - cost_trial) / cost;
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
        if decrease <= problem.options.cost_tolerance {
            stop_reason = "cost decrease below tolerance".into();
            break;
        }
        if cost <= 1e-24 {
            stop_reason = "residuals vanish".into();
            break;
        }
    }
    Ok(LmFit { values: to_values(&x), cost, iterations, stop_reason })
}

/// The starting points: `initial` first, then points drawn uniformly in
/// the box of ±`start_spread` around it (clipped to the bounds).
pub fn start_points(ids: &[ParamId], initial: &[f64], options: &IdentifyOptions) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut out = vec![initial.to_vec()];
    for _ in 1..options.starts.max(1) {
        out.push(
            ids.iter()
                .zip(initial)
                .map(|(id, v)| {
                    let (lo, hi) = id.bounds();
                    let half = options.start_spread * v.abs().max(1e-3);
                    let (a, b) = ((v - half).max(lo), (v + half).min(hi));
                    if b > a { rng.random_range(a..=b) } else { a }
                })
                .collect(),
        );
    }
    out
}

/// Identification: bounded Levenberg–Marquardt from several starts (in
/// parallel), the best kept, then block-robust 95 % intervals and the
/// identifiability analysis at the best. `progress(start, iteration, cost)`
/// is called after every iteration of every start.
pub fn identify(
    problem: &Problem,
    initial: &[f64],
    progress: &(dyn Fn(usize, usize, f64) + Sync),
) -> Result<Estimate, DynError> {
    let n = problem.ids.len();
    if n == 0 || initial.len() != n {
        return Err(DynError::Identify("choose at least one parameter and give one initial value each".into()));
    }
    if problem.runs.is_empty() {
        return Err(DynError::Identify("no runs to fit".into()));
    }
    let scale: Vec<f64> = initial.iter().map(|v| if v.abs() > 0.0 { v.abs() } else { 1.0 }).collect();
    let r_initial = problem.residuals(initial)?;
    let m = r_initial.len();
    let dof = m as i64 - n as i64 - problem.nuisance() as i64;
    if dof < 1 {
        return Err(DynError::Identify(format!(
            "{m} residuals for {n} parameters and {} nuisance parameters",
            problem.nuisance()
        )));
    }
    let starts = start_points(&problem.ids, initial, &problem.options);
    let fits: Vec<Result<LmFit, DynError>> = starts
        .par_iter()
        .enumerate()
        .map(|(k, s)| levenberg_marquardt(problem, s, &scale, &|i, c| progress(k, i, c)))
        .collect();
    let best = fits
        .iter()
        .enumerate()
        .filter_map(|(k, f)| f.as_ref().ok().map(|f| (k, f)))
        .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost))
        .map(|(k, _)| k);
    let Some(best) = best else {
        return Err(fits.into_iter().find_map(Result::err).unwrap_or(DynError::Identify("no start converged".into())));
    };
    let fit = fits[best].as_ref().map_err(Clone::clone)?;
    let values = fit.values.clone();

    // Uncertainty and identifiability at the best.
    let r = problem.residuals(&values)?;
    let j = problem.central_jacobian(&values, problem.options.interval_fd_step)?;
    let blocks = residual_blocks(problem.runs, problem.options.block_s);
    let unc = RobustCovariance::new(&j, &r, &blocks, problem.nuisance())?;
    let t = student_t_975(unc.blocks as f64 - 1.0);
    let params: Vec<Estimated> = problem
        .ids
        .iter()
        .enumerate()
        .map(|(i, id)| {
            let std = finite_sqrt(unc.robust[(i, i)]);
            let (blo, bhi) = id.bounds();
            let ci95 = [values[i] - t * std, values[i] + t * std];
            let reaches = ci95[0] < blo || ci95[1] > bhi;
            let rel = t * std / values[i].abs().max(1e-12);
            Estimated {
                name: id.name().to_string(),
                initial: initial[i],
                value: values[i],
                std_error: std,
                std_error_white: finite_sqrt(unc.white[(i, i)]),
                ci95,
                at_bound: values[i] <= blo || values[i] >= bhi,
                interval_reaches_bound: reaches,
                determined: Determination::of(rel, reaches),
            }
        })
        .collect();
    let names: Vec<&str> = problem.ids.iter().map(|id| id.name()).collect();
    let identifiability = Identifiability::new(&names, &values, &j, &unc, t);

    // Where the other starts ended, judged by the best's intervals.
    let threshold = 0.5 * unc.inflation * unc.s2 * chi2_95(n);
    let mut start_results: Vec<StartResult> = fits
        .iter()
        .enumerate()
        .map(|(k, f)| match f {
            Ok(f) => {
                let inside = f.values.iter().zip(&params).all(|(v, p)| *v >= p.ci95[0] && *v <= p.ci95[1]);
                let verdict = if k == best {
                    "best"
                } else if inside {
                    "same minimum"
                } else if f.cost - fit.cost > threshold {
                    "local minimum"
                } else {
                    "same cost, other values"
                };
                StartResult {
                    initial: starts[k].clone(),
                    values: f.values.clone(),
                    cost: f.cost,
                    iterations: f.iterations,
                    stop_reason: f.stop_reason.clone(),
                    verdict: verdict.into(),
                }
            }
            Err(e) => StartResult {
                initial: starts[k].clone(),
                values: Vec::new(),
                cost: f64::NAN,
                iterations: 0,
                stop_reason: e.to_string(),
                verdict: format!("failed: {e}"),
            },
        })
        .collect();
    start_results.sort_by_key(|s| s.verdict != "best");
    let starts_agree = start_results.iter().all(|s| s.verdict == "best" || s.verdict == "same minimum");
    let mut identifiability = identifiability;
    for (p, id) in params.iter().zip(&problem.ids) {
        if p.interval_reaches_bound && !identifiability.undetermined.contains(&p.name) {
            let (lo, hi) = id.bounds();
            identifiability.undetermined.push(p.name.clone());
            identifiability.warnings.push(format!(
                "{} is not determined: its 95 % interval [{:.4}, {:.4}] reaches past its bounds [{lo}, {hi}]",
                p.name, p.ci95[0], p.ci95[1]
            ));
        }
    }
    for s in &start_results {
        if s.verdict == "local minimum" {
            identifiability.warnings.push(format!(
                "a start from {} ended at {} with a higher cost ({:.4e} vs {:.4e}; {}): a local minimum or a slow valley, the best of the starts is reported",
                list(&s.initial),
                list(&s.values),
                s.cost,
                fit.cost,
                s.stop_reason
            ));
        } else if s.verdict == "same cost, other values" {
            identifiability.warnings.push(format!(
                "a start from {} ended at {} outside the 95 % intervals with the same cost: the runs leave a flat direction",
                list(&s.initial),
                list(&s.values)
            ));
        }
    }

    let identified = problem.with_values(&values);
    let rmse = problem.runs.iter().map(|r| r.rmse(&identified, problem.options.dt)).collect::<Result<_, _>>()?;
    Ok(Estimate {
        params,
        interval_method: format!(
            "block-robust (sandwich) covariance over {} blocks of {} s per run, t quantile with {} degrees of freedom{}",
            unc.blocks,
            problem.options.block_s,
            unc.blocks - 1,
            if problem.options.fit_start_pose { "; start pose of each run fitted" } else { "" }
        ),
        blocks: unc.blocks,
        cost_initial: half_norm2(&r_initial),
        cost_final: fit.cost,
        iterations: fit.iterations,
        residuals: m,
        nuisance: problem.nuisance(),
        residual_std: unc.s2.sqrt(),
        measurement_noise: measurement_noise(problem.runs),
        heading_weight_m: problem.heading_weight(),
        stop_reason: fit.stop_reason.clone(),
        starts: start_results,
        starts_agree,
        identifiability,
        fit: rmse,
    })
}

/// Values as text with four significant digits.
fn list(values: &[f64]) -> String {
    let parts: Vec<String> = values.iter().map(|v| format!("{v:.4}")).collect();
    format!("({})", parts.join(", "))
}

/// RMSE of x, y, ψ of each held-back run under `params`, simulated in parallel.
pub fn validate(params: &BaseParams, runs: &[PreparedRun], dt: f64) -> Result<Vec<RunRmse>, DynError> {
    runs.par_iter().map(|r| r.rmse(params, dt)).collect()
}
