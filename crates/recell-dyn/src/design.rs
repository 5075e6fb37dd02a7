//! Which runs would determine the parameters: each candidate run (one of
//! each of the dissertation's types IN, CN, IY, CY, and the designed
//! excitations of [`crate::generate::EXCITATIONS`]) is simulated noise-free
//! at the identified values, its Jacobian is taken, and the Fisher
//! information it would add to that of the runs given predicts how much
//! each parameter's 95 % interval would shrink.
//!
//! The prediction is a block-robust covariance as the identification would
//! compute it: the candidate's information JᵀJ joins that of the runs
//! given, and the middle of the sandwich gains the candidate's rows
//! weighted by the fitted noise variance of their channel (x, y, heading),
//! as if its residuals were independent at the level of the runs given.
//! The shrink factor (predicted over present robust standard error) is
//! applied to the estimate's interval.

use nalgebra::{DMatrix, DVector, Isometry3, SymmetricEigen};
use rayon::prelude::*;
use recell_kin::Chain;
use recell_kin::rnea::ArmInertials;
use serde::Serialize;

use crate::DynError;
use crate::generate::{GeneratorOptions, SCENARIOS, Scenario, excitation_scenarios, generate_run};
use crate::identify::{Determination, Estimate, IdentifyOptions, PreparedRun, Problem};
use crate::model::BaseModel;
use crate::uncertainty::{RobustCovariance, residual_blocks, sandwich};

/// The candidate runs: the first run of each of the dissertation's types,
/// then the designed excitations, with the index [`generate_run`] takes.
pub fn candidates() -> Vec<(usize, Scenario)> {
    let mut out: Vec<(usize, Scenario)> = Vec::new();
    for (i, s) in SCENARIOS.iter().enumerate() {
        if !out.iter().any(|(_, c)| c.kind() == s.kind()) {
            out.push((i, *s));
        }
    }
    out.extend(excitation_scenarios());
    out
}

/// What one candidate run would add.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// Run name (e.g. `CY1`, `ON1`).
    pub run: String,
    /// Its type (IN, CN, IY, CY, or ON, SN for the designed excitations).
    pub kind: String,
    /// Whether it is one of the dissertation's run types.
    pub dissertation: bool,
    /// Predicted standard error with it over the standard error without, per parameter (≤ 1).
    pub shrink: Vec<f64>,
    /// Predicted relative 95 % half-width of each parameter with it added.
    pub half_width_with: Vec<f64>,
    /// Condition number of the Fisher information with it added.
    pub fisher_condition_with: f64,
}

/// The design analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunDesign {
    /// Parameter names, the order of the vectors.
    pub names: Vec<String>,
    /// Relative 95 % half-width of each parameter now (robust).
    pub half_width_now: Vec<f64>,
    /// Every candidate.
    pub candidates: Vec<Candidate>,
    /// For each parameter not well determined: which run would determine it best.
    pub suggestions: Vec<String>,
}

/// Predicts, for every candidate run, the intervals the identification
/// would give with that run added to `problem`'s runs.
pub fn suggest_runs(
    problem: &Problem,
    estimate: &Estimate,
    arm: Option<(&Chain, &ArmInertials)>,
) -> Result<RunDesign, DynError> {
    let values = estimate.values();
    let n = values.len();
    let truth = problem.with_values(&values);
    let model = BaseModel::new(truth.clone())?;
    let s2 = estimate.residual_std.powi(2).max(f64::MIN_POSITIVE);
    let exact = GeneratorOptions {
        position_noise_m: 0.0,
        heading_noise_rad: 0.0,
        mocap_from_mir: Isometry3::identity(),
        dt: problem.options.dt,
        ..GeneratorOptions::default()
    };
    let step = problem.options.interval_fd_step;
    // The robust covariance of the runs given, and their noise per channel (x, y, heading).
    let r = problem.residuals(&values)?;
    let j = problem.central_jacobian(&values, step)?;
    let blocks = residual_blocks(problem.runs, problem.options.block_s);
    let now = RobustCovariance::new(&j, &r, &blocks, problem.nuisance())?;
    let channel: Vec<f64> = (0..3)
        .map(|c| {
            let v: Vec<f64> = r.iter().skip(c).step_by(3).map(|e| e * e).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        })
        .collect();
    let half_width_now: Vec<f64> =
        estimate.params.iter().map(|p| 0.5 * (p.ci95[1] - p.ci95[0]) / p.value.abs()).collect();
    let relative = DMatrix::from_diagonal(&DVector::from_iterator(n, values.iter().map(|v| v.abs().max(1e-12))));
    let list = candidates();
    let added: Vec<Result<Candidate, DynError>> = list
        .par_iter()
        .map(|(index, scenario)| {
            let run = generate_run(&truth, *index, scenario, arm, &exact, None)?;
            let prepared = [PreparedRun::new(&model, run, arm)?];
            // The weight of the runs given: the candidate is noise-free.
            let options =
                IdentifyOptions { heading_weight_m: Some(problem.heading_weight()), ..problem.options.clone() };
            let p = Problem { runs: &prepared, options, ..problem.clone() };
            let jc = p.central_jacobian(&values, step)?;
            // Its information, and the middle of the sandwich it would add with
            // independent noise of the fitted level in each channel.
            let info = now.information.clone() + jc.transpose() * &jc;
            let mut meat = now.meat.clone();
            for (k, row) in jc.row_iter().enumerate() {
                meat += row.transpose() * row * channel[k % 3];
            }
            let (robust, _) = sandwich(&info, &meat, now.factor, now.s2);
            let shrink: Vec<f64> =
                (0..n).map(|i| (robust[(i, i)] / now.robust[(i, i)]).max(0.0).sqrt().min(1.0)).collect();
            let fisher = &relative * info * &relative / s2;
            let eig = SymmetricEigen::new(fisher).eigenvalues;
            let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0_f64), |(a, b), v| (a.min(*v), b.max(*v)));
            Ok(Candidate {
                run: scenario.name.to_string(),
                kind: scenario.kind().to_string(),
                dissertation: SCENARIOS.iter().any(|s| s.name == scenario.name),
                half_width_with: shrink.iter().zip(&half_width_now).map(|(s, h)| s * h).collect(),
                shrink,
                fisher_condition_with: if lo > 0.0 { hi / lo } else { f64::INFINITY },
            })
        })
        .collect();
    let candidates: Vec<Candidate> = added.into_iter().collect::<Result<_, _>>()?;
    let mut suggestions = Vec::new();
    for (i, p) in estimate.params.iter().enumerate() {
        if p.determined == Determination::Well {
            continue;
        }
        let best = |dissertation: bool| {
            candidates
                .iter()
                .filter(|c| c.dissertation == dissertation)
                .min_by(|a, b| a.shrink[i].total_cmp(&b.shrink[i]))
        };
        let mut text = format!("{} (now ±{:.1} %):", p.name, 100.0 * half_width_now[i]);
        if let Some(c) = best(true) {
            text += &format!(
                " of the dissertation's run types, adding one {} run ({}) would bring it to ±{:.1} %",
                c.kind,
                c.run,
                100.0 * c.half_width_with[i]
            );
        }
        if let Some(c) = best(false) {
            text +=
                &format!("; the designed excitation {} ({}) to ±{:.1} %", c.run, c.kind, 100.0 * c.half_width_with[i]);
        }
        suggestions.push(text);
    }
    Ok(RunDesign {
        names: estimate.params.iter().map(|p| p.name.clone()).collect(),
        half_width_now,
        candidates,
        suggestions,
    })
}
