//! The cross-entropy method over a box, minimising a score (the run's
//! smallest separation: a contact scores at or below zero).
//!
//! Why CEM and not CMA-ES: the budgets are small (tens to a few hundred
//! runs), the runs come in parallel batches (one batch is one sharded
//! sweep), the parameters are few (≤ 10) and bounded, and the score is
//! noisy (each run has its own sensor noise). CEM's update — a Gaussian
//! per parameter refitted to the best runs so far — needs no step-size or
//! covariance learning to work with batches of ten, is insensitive to the
//! score's scale, and is the method rare-event simulation built for
//! exactly this search (Rubinstein and Kroese, *The Cross-Entropy Method*,
//! 2004). CMA-ES learns correlations between parameters but needs more
//! evaluations than these budgets allow to do so.
//!
//! The first batch is a Latin hypercube over the box (or uniform, as random
//! sampling draws): every parameter's range cut into as many strata as the
//! batch has runs, one run in each, so no fifth of a range that holds the
//! worst cases is left out by chance. Each later batch is drawn from
//! per-parameter Gaussians fitted to the elite (the best `elite_fraction`
//! of every run so far), smoothed with the previous fit and clamped to the
//! box. A share `bound_probes` of every batch are bound probes: the run as
//! drawn, each parameter moved to its nearer bound with probability ½.
//! Worst cases of faults and behaviours often sit on a bound (no latency,
//! the fastest reach, the longest intrusion), where neither uniform draws
//! nor Gaussians fitted to interior runs put any run; falsification tools
//! sample the box's corners for the same reason (S-TaLiRo, Breach).
//!
//! The last `refine_fraction` of the budget refines the best point found
//! with a (1+λ) evolution strategy: each batch is mirrored pairs
//! `best ± step ⊙ z` (z standard normal, clamped to the box, so a step past
//! a bound lands on it); the step doubles after a batch that found a worse
//! case for the robot and halves after one that did not (Rechenberg's
//! success rule; mirrored sampling after Brockhoff et al., 2010). CEM's
//! refits interpolate between the elite and so stop short of a worst case
//! on the box's edge or beyond the elite's spread; the strategy walks
//! there. The step starts at CEM's spread and stays between
//! `min_std_fraction` and half of each range.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Settings of a search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CemOptions {
    /// Runs in all.
    pub budget: usize,
    /// Runs per batch.
    pub batch: usize,
    /// Fraction of the runs so far that the next fit uses.
    pub elite_fraction: f64,
    /// Weight of the new fit against the previous one (1: no smoothing).
    pub smoothing: f64,
    /// Smallest standard deviation, as a fraction of the parameter's range.
    pub min_std_fraction: f64,
    /// Seed of the draws.
    pub seed: u64,
    /// Fraction of the budget spent refining the best point (0: CEM alone).
    pub refine_fraction: f64,
    /// How the first batch covers the box.
    pub first_batch: FirstBatch,
    /// Share of the first batch's runs that are bound probes: the run as
    /// drawn, with each parameter snapped to its nearer bound with
    /// probability ½. Later batches put a parameter on a bound with the
    /// chance refitted to the elite's share on it (0: no probes, and no
    /// such refit).
    pub bound_probes: f64,
}

/// How the first batch of the search covers the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FirstBatch {
    /// Each run uniform over the box, independently (as random sampling).
    Uniform,
    /// A Latin hypercube: each parameter's range cut into as many equal
    /// strata as the batch has runs, one run in each, the strata paired
    /// across parameters at random.
    LatinHypercube,
}

impl Default for CemOptions {
    fn default() -> Self {
        Self {
            budget: 100,
            batch: 10,
            elite_fraction: 0.2,
            smoothing: 0.7,
            min_std_fraction: 0.02,
            seed: 0,
            refine_fraction: 0.3,
            first_batch: FirstBatch::LatinHypercube,
            bound_probes: 0.2,
        }
    }
}

/// One evaluated point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluated {
    /// Which batch, 0-based.
    pub batch: usize,
    /// Whether it came from the refinement stage.
    pub refine: bool,
    /// The parameters.
    pub point: Vec<f64>,
    /// The score (lower is worse for the robot).
    pub score: f64,
}

/// The search's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Search {
    /// Every run in order.
    pub evaluated: Vec<Evaluated>,
    /// Index in `evaluated` of the lowest score.
    pub best: usize,
    /// Mean of the sampling distribution after each batch (in the
    /// refinement stage: the best point).
    pub means: Vec<Vec<f64>>,
    /// Its standard deviations after each batch (in the refinement stage:
    /// the step).
    pub stds: Vec<Vec<f64>>,
}

impl Search {
    /// The lowest score and its point.
    pub fn worst_case(&self) -> &Evaluated {
        &self.evaluated[self.best]
    }
}

/// Minimises `evaluate` over the box `bounds` (`[lo, hi]` per parameter).
/// `evaluate` gets one batch of points and returns their scores in order;
/// a NaN score counts as the best possible (the run says nothing).
pub fn minimise<E>(
    bounds: &[[f64; 2]],
    options: &CemOptions,
    mut evaluate: impl FnMut(usize, &[Vec<f64>]) -> Result<Vec<f64>, E>,
) -> Result<Search, E> {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let dims = bounds.len();
    let mut mean: Vec<f64> = bounds.iter().map(|b| 0.5 * (b[0] + b[1])).collect();
    let mut std: Vec<f64> = bounds.iter().map(|b| 0.5 * (b[1] - b[0])).collect();
    let floor: Vec<f64> = bounds.iter().map(|b| options.min_std_fraction * (b[1] - b[0])).collect();
    // The chance that a later batch's run has a parameter on its lower or
    // upper bound: at first the first batch's share of probes on each
    // bound, then refitted to the elite's share on it.
    let probe_share = options.bound_probes.clamp(0.0, 1.0);
    let mut at_bound: Vec<[f64; 2]> = vec![[0.25 * probe_share; 2]; dims];
    let batch = options.batch.max(1);
    let mut evaluated: Vec<Evaluated> = Vec::with_capacity(options.budget);
    let (mut means, mut stds) = (Vec::new(), Vec::new());
    let refine_runs = ((options.refine_fraction.clamp(0.0, 1.0) * options.budget as f64).round() as usize)
        .min(options.budget.saturating_sub(batch));
    let global_runs = options.budget - refine_runs;
    let half: Vec<f64> = bounds.iter().map(|b| 0.5 * (b[1] - b[0])).collect();
    let worst_index =
        |e: &[Evaluated]| (0..e.len()).min_by(|&i, &j| e[i].score.total_cmp(&e[j].score).then(i.cmp(&j))).unwrap_or(0);
    // The refinement's centre (index of its best run) and step, set when
    // the stage begins.
    let mut centre: Option<(usize, Vec<f64>)> = None;
    let mut b = 0;
    while evaluated.len() < options.budget {
        let refine = evaluated.len() >= global_runs && !evaluated.is_empty();
        let n =
            if refine { batch.min(options.budget - evaluated.len()) } else { batch.min(global_runs - evaluated.len()) };
        let points: Vec<Vec<f64>> = if refine {
            let (c, step) = centre.get_or_insert_with(|| {
                (worst_index(&evaluated), (0..dims).map(|d| std[d].clamp(floor[d], half[d])).collect())
            });
            let c = &evaluated[*c].point;
            let mut pts = Vec::with_capacity(n);
            while pts.len() < n {
                let z: Vec<f64> = (0..dims).map(|_| StandardNormal.sample(&mut rng)).collect();
                for sign in [1.0, -1.0] {
                    if pts.len() < n {
                        pts.push(
                            (0..dims)
                                .map(|d| {
                                    (c[d] + sign * step[d] * z[d]).clamp(bounds[d][0], bounds[d][1].max(bounds[d][0]))
                                })
                                .collect(),
                        );
                    }
                }
            }
            pts
        } else {
            let mut pts: Vec<Vec<f64>> = if b == 0 && options.first_batch == FirstBatch::LatinHypercube {
                latin_hypercube(bounds, n, &mut rng)
            } else {
                (0..n)
                    .map(|_| {
                        (0..dims)
                            .map(|d| {
                                let [lo, hi] = bounds[d];
                                if hi <= lo {
                                    lo
                                } else if b == 0 {
                                    rng.random_range(lo..=hi)
                                } else {
                                    let [p_lo, p_hi] = at_bound[d];
                                    let u = if p_lo + p_hi > 0.0 { rng.random::<f64>() } else { 1.0 };
                                    if u < p_lo {
                                        lo
                                    } else if u < p_lo + p_hi {
                                        hi
                                    } else {
                                        let z: f64 = StandardNormal.sample(&mut rng);
                                        (mean[d] + std[d] * z).clamp(lo, hi)
                                    }
                                }
                            })
                            .collect()
                    })
                    .collect()
            };
            let probes = if b == 0 { ((probe_share * n as f64).round() as usize).min(n) } else { 0 };
            for p in &mut pts[n - probes..] {
                snap_to_bounds(p, bounds, &mut rng);
            }
            pts
        };
        let scores = evaluate(b, &points)?;
        let first_new = evaluated.len();
        for (point, score) in points.into_iter().zip(scores) {
            evaluated.push(Evaluated {
                batch: b,
                refine,
                point,
                score: if score.is_nan() { f64::INFINITY } else { score },
            });
        }
        if let (true, Some((best, step))) = (refine, centre.as_mut()) {
            let new_best = (first_new..evaluated.len())
                .min_by(|&i, &j| evaluated[i].score.total_cmp(&evaluated[j].score).then(i.cmp(&j)))
                .unwrap_or(*best);
            // A worse case for the robot doubles the step, a tie (a plateau
            // of the score) moves the centre and keeps the step, else it
            // halves.
            let (new_score, old_score) = (evaluated[new_best].score, evaluated[*best].score);
            let factor = if new_score < old_score {
                2.0
            } else if new_score == old_score {
                1.0
            } else {
                0.5
            };
            if new_score <= old_score {
                *best = new_best;
            }
            for d in 0..dims {
                step[d] = (step[d] * factor).clamp(floor[d], half[d]);
            }
            means.push(evaluated[*best].point.clone());
            stds.push(step.clone());
            b += 1;
            continue;
        }
        // Refit to the elite of every run so far.
        let mut order: Vec<usize> = (0..evaluated.len()).collect();
        order.sort_by(|&i, &j| evaluated[i].score.total_cmp(&evaluated[j].score).then(i.cmp(&j)));
        // The elite, with every run tied with its last one: a plateau of the
        // score says nothing of where to go, so the fit keeps all of it.
        let k = ((options.elite_fraction * evaluated.len() as f64).ceil() as usize).clamp(1, evaluated.len());
        let last = evaluated[order[k - 1]].score;
        let k = order.iter().take_while(|&&i| evaluated[i].score <= last).count();
        let elite = &order[..k];
        for d in 0..dims {
            let m = elite.iter().map(|&i| evaluated[i].point[d]).sum::<f64>() / elite.len() as f64;
            let v = elite.iter().map(|&i| (evaluated[i].point[d] - m).powi(2)).sum::<f64>() / elite.len() as f64;
            let a = options.smoothing;
            mean[d] = a * m + (1.0 - a) * mean[d];
            std[d] = (a * v.sqrt() + (1.0 - a) * std[d]).max(floor[d]);
            if probe_share > 0.0 {
                for (side, bound) in bounds[d].iter().enumerate() {
                    let share = elite.iter().filter(|&&i| evaluated[i].point[d] == *bound).count() as f64 / k as f64;
                    at_bound[d][side] = a * share + (1.0 - a) * at_bound[d][side];
                }
            }
        }
        means.push(mean.clone());
        stds.push(std.clone());
        b += 1;
    }
    let best = worst_index(&evaluated);
    Ok(Search { evaluated, best, means, stds })
}

/// `n` points of a Latin hypercube over the box: along every parameter
/// exactly one point in each of `n` equal strata, uniform within it, the
/// strata of different parameters paired by independent random
/// permutations (McKay, Beckman and Conover, 1979).
fn latin_hypercube(bounds: &[[f64; 2]], n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    let mut pts = vec![Vec::with_capacity(bounds.len()); n];
    for &[lo, hi] in bounds {
        let mut strata: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            strata.swap(i, rng.random_range(0..=i));
        }
        for (p, k) in pts.iter_mut().zip(strata) {
            p.push(if hi <= lo { lo } else { lo + (hi - lo) * (k as f64 + rng.random::<f64>()) / n as f64 });
        }
    }
    pts
}

/// Makes `p` a bound probe: each parameter, with probability ½, moves to
/// the bound of its range nearer to it.
fn snap_to_bounds(p: &mut [f64], bounds: &[[f64; 2]], rng: &mut ChaCha8Rng) {
    for (x, &[lo, hi]) in p.iter_mut().zip(bounds) {
        if hi > lo && rng.random_bool(0.5) {
            *x = if *x - lo <= hi - *x { lo } else { hi };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The distance to a worst point off the box's centre: random sampling
    /// with ten times the runs lands near it by chance, the search walks
    /// towards it.
    fn pit(p: &[f64]) -> f64 {
        p.iter().zip([0.71, 0.23, 0.55]).map(|(x, c)| (x - c) * (x - c)).sum::<f64>().sqrt()
    }

    #[test]
    fn search_beats_ten_times_the_random_runs() {
        let bounds = [[0.0, 1.0]; 3];
        let mut wins = 0;
        for seed in 0..10 {
            let options = CemOptions { budget: 60, batch: 10, seed, ..CemOptions::default() };
            let s = minimise(&bounds, &options, |_, pts| Ok::<_, ()>(pts.iter().map(|p| pit(p)).collect())).unwrap();
            assert_eq!(s.evaluated.len(), 60);
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
            let random = (0..600)
                .map(|_| pit(&[rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()]))
                .fold(f64::INFINITY, f64::min);
            if s.worst_case().score <= random {
                wins += 1;
            }
        }
        // Sampling at random with 60 runs would be at least as good as 600
        // in 60/660 ≈ 9 % of the seeds; the search is in most of them.
        assert!(wins >= 6, "the search beat random sampling in {wins} of 10");
    }

    /// A worst case on the box's edge (p0 = 0) with a valley across the
    /// other two parameters.
    fn edge(p: &[f64]) -> f64 {
        p[0] + (p[1] - 0.3).powi(2) + 2.0 * (p[2] - 0.6).powi(2)
    }

    /// The worst case the search finds with 20 runs, and the worst of 200
    /// random samples, for one seed.
    fn edge_search(seed: u64, refine_fraction: f64) -> (f64, f64) {
        let bounds = [[0.0, 1.0]; 3];
        let options = CemOptions { budget: 20, batch: 5, seed, refine_fraction, ..CemOptions::default() };
        let s = minimise(&bounds, &options, |_, pts| Ok::<_, ()>(pts.iter().map(|p| edge(p)).collect())).unwrap();
        assert_eq!(s.evaluated.len(), 20);
        assert_eq!(s.evaluated.iter().filter(|e| e.refine).count(), (20.0 * refine_fraction) as usize);
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        let random = (0..200)
            .map(|_| edge(&[rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()]))
            .fold(f64::INFINITY, f64::min);
        (s.worst_case().score, random)
    }

    #[test]
    fn the_refinement_reaches_a_worst_case_on_the_edge_that_cem_alone_stops_short_of() {
        let (mut deeper, mut refined_wins, mut cem_wins) = (0, 0, 0);
        for seed in 0..20 {
            let (refined, random) = edge_search(seed, 0.5);
            let (cem, _) = edge_search(seed, 0.0);
            deeper += usize::from(refined < cem);
            refined_wins += usize::from(refined <= random);
            cem_wins += usize::from(cem <= random);
        }
        assert!(
            deeper >= 12 && refined_wins > cem_wins,
            "deeper {deeper}, refined {refined_wins}, CEM alone {cem_wins} of 20 seeds"
        );
    }

    /// A plateau (every run scores the same) with a narrow slab below it,
    /// like the arm's sensor latency: below 7 % of its range the operator is
    /// seen late enough to come close, above it every run scores alike.
    fn slab(p: &[f64]) -> f64 {
        if p[0] < 0.07 { 0.5 + (p[0] - 0.05).abs() + 0.1 * p[1] } else { 1.0 }
    }

    #[test]
    fn a_plateau_keeps_the_search_wide_and_moves_the_refinement() {
        let bounds = [[0.0, 1.0]; 2];
        // On a flat score every run is in the elite, so the fit stays as wide
        // as the uniform runs (0.29 of the range) instead of
        // shrinking onto one arbitrary run; the refinement walks the
        // plateau with its step kept.
        let options = CemOptions { budget: 30, batch: 5, refine_fraction: 0.5, ..CemOptions::default() };
        let flat = minimise(&bounds, &options, |_, pts| Ok::<_, ()>(vec![1.0; pts.len()])).unwrap();
        let cem_batches = flat.evaluated.iter().filter(|e| !e.refine).count() / 5;
        assert_eq!(cem_batches, 3);
        // (Refitted to one run, as without the ties, it would be about
        // 0.3^3 · 0.5 ≈ 0.014 plus the elite's small spread.)
        let std = &flat.stds[cem_batches - 1];
        assert!(std.iter().all(|&s| s > 0.1), "CEM's spread on a plateau {std:?}");
        let steps = &flat.stds[cem_batches..];
        assert!(steps.windows(2).all(|w| w[0] == w[1]), "the refinement's step on a plateau {steps:?}");
        let centres = &flat.means[cem_batches..];
        assert!(centres.windows(2).all(|w| w[0] != w[1]), "the refinement's centre stays on a plateau");
        // Below the plateau: the search finds the slab in most seeds.
        let found = (0..20)
            .filter(|&seed| {
                let options = CemOptions { budget: 20, batch: 5, seed, ..CemOptions::default() };
                let s =
                    minimise(&bounds, &options, |_, pts| Ok::<_, ()>(pts.iter().map(|p| slab(p)).collect())).unwrap();
                s.worst_case().score < 1.0
            })
            .count();
        assert!(found >= 12, "the slab found in {found} of 20 seeds");
    }

    /// The stratum (0..n) of each parameter of each point of a batch of n.
    fn strata(points: &[&Evaluated], bounds: &[[f64; 2]]) -> Vec<Vec<usize>> {
        let n = points.len() as f64;
        (0..bounds.len())
            .map(|d| {
                let [lo, hi] = bounds[d];
                let mut k: Vec<usize> = points
                    .iter()
                    .map(|e| (((e.point[d] - lo) / (hi - lo) * n) as usize).min(points.len() - 1))
                    .collect();
                k.sort();
                k
            })
            .collect()
    }

    #[test]
    fn a_latin_hypercube_first_batch_has_one_run_in_each_stratum_of_every_parameter() {
        let bounds = [[0.0, 1.0], [-8.0, 4.0], [0.0, 0.15], [5.0, 5.0]];
        let (mut uniform_stratified, mut spread) = (0, 0);
        for seed in 0..20 {
            for first_batch in [FirstBatch::LatinHypercube, FirstBatch::Uniform] {
                let options =
                    CemOptions { budget: 14, batch: 7, seed, first_batch, bound_probes: 0.0, ..CemOptions::default() };
                let s = minimise(&bounds, &options, |_, pts| Ok::<_, ()>(pts.iter().map(|p| p[0]).collect())).unwrap();
                let first: Vec<&Evaluated> = s.evaluated.iter().filter(|e| e.batch == 0).collect();
                assert_eq!(first.len(), 7);
                assert!(first.iter().all(|e| e.point[3] == 5.0));
                let k = strata(&first, &bounds[..3]);
                let stratified = k.iter().all(|k| *k == (0..7).collect::<Vec<_>>());
                if first_batch == FirstBatch::LatinHypercube {
                    assert!(stratified, "seed {seed}: strata {k:?}");
                    // The strata are paired at random, not along the diagonal.
                    spread += usize::from(first.iter().any(|e| {
                        let a = (e.point[0] * 7.0) as usize;
                        let b = ((e.point[1] + 8.0) / 12.0 * 7.0) as usize;
                        a != b
                    }));
                } else {
                    uniform_stratified += usize::from(stratified);
                }
            }
        }
        // Seven uniform runs fill the seven strata of one parameter with
        // probability 7!/7^7 ≈ 0.6 %, of three at once almost never.
        assert_eq!(uniform_stratified, 0);
        assert!(spread >= 19, "the strata paired along the diagonal in {} of 20 seeds", 20 - spread);
    }

    #[test]
    fn bound_probes_snap_half_the_parameters_and_later_batches_follow_the_elite_onto_a_bound() {
        let bounds = [[0.0, 1.0], [-2.0, 3.0], [0.0, 0.15]];
        let on_bound = |x: f64, d: usize| x == bounds[d][0] || x == bounds[d][1];
        // The worst case on the low bound of the first parameter, or inside
        // the box (`pit`).
        let corner = |p: &[f64]| p[0] + 0.01 * (p[1] - 0.5).abs();
        let (mut snapped, mut drawn_on_bound, mut probe_coordinates) = (0, 0, 0);
        let (mut corner_last, mut pit_last, mut last_runs) = (0, 0, 0);
        for seed in 0..20 {
            let options = CemOptions {
                budget: 20,
                batch: 5,
                seed,
                bound_probes: 0.4,
                refine_fraction: 0.0,
                ..CemOptions::default()
            };
            let s = minimise(&bounds, &options, |_, pts| Ok::<_, ()>(pts.iter().map(|p| corner(p)).collect())).unwrap();
            // The first batch: three runs of the hypercube, two probes.
            for (i, e) in s.evaluated.iter().take(5).enumerate() {
                for (d, &x) in e.point.iter().enumerate() {
                    assert!((bounds[d][0]..=bounds[d][1]).contains(&x));
                    if i < 3 {
                        drawn_on_bound += usize::from(on_bound(x, d));
                    } else {
                        snapped += usize::from(on_bound(x, d));
                        probe_coordinates += 1;
                    }
                }
            }
            corner_last += s.evaluated[15..].iter().filter(|e| e.point[0] == 0.0).count();
            let unit = [[0.0, 1.0]; 3];
            let t = minimise(&unit, &options, |_, pts| Ok::<_, ()>(pts.iter().map(|p| pit(p)).collect())).unwrap();
            pit_last += t.evaluated[15..].iter().flat_map(|e| &e.point).filter(|&&x| x == 0.0 || x == 1.0).count();
            last_runs += 5;
        }
        assert_eq!(drawn_on_bound, 0);
        let share = snapped as f64 / probe_coordinates as f64;
        assert!((0.35..0.65).contains(&share), "share of the probes' parameters on a bound {share}");
        // Where the elite is on a bound, most of the last batch is there too;
        // where it is inside, few parameters of the last batch are on one.
        let corner_share = corner_last as f64 / last_runs as f64;
        let pit_share = pit_last as f64 / (3 * last_runs) as f64;
        assert!(corner_share > 0.5, "last batch on the worst case's bound: {corner_share}");
        assert!(pit_share < 0.1, "last batch's parameters on a bound with the worst case inside: {pit_share}");
    }

    #[test]
    fn points_stay_in_the_box_and_nan_scores_do_not_win() {
        let bounds = [[-1.0, 1.0], [2.0, 2.0]];
        let options = CemOptions { budget: 25, batch: 10, refine_fraction: 0.5, ..CemOptions::default() };
        let s = minimise(&bounds, &options, |b, pts| {
            Ok::<_, ()>(pts.iter().enumerate().map(|(k, p)| if b == 0 && k == 0 { f64::NAN } else { p[0] }).collect())
        })
        .unwrap();
        assert_eq!(s.evaluated.len(), 25);
        // 12 runs of CEM (10 + 2), 13 of refinement (10 + 3).
        assert_eq!(s.means.len(), 4);
        assert_eq!(s.evaluated.iter().filter(|e| e.refine).count(), 13);
        assert!(s.evaluated.iter().all(|e| (-1.0..=1.0).contains(&e.point[0]) && e.point[1] == 2.0));
        assert!(s.worst_case().score.is_finite() && s.worst_case().score < -0.5);
        let e = minimise(&bounds, &options, |_, _| Err::<Vec<f64>, _>("boom")).unwrap_err();
        assert_eq!(e, "boom");
    }
}
