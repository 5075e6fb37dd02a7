//! Monte Carlo sweeps: many runs of one scenario with parameters drawn
//! uniformly from ranges, one seed per sample, in parallel (rayon).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::scenario::{Scenario, ScenarioError, Source, parse_value, set_value};
use crate::world::{RunOptions, World};

/// One varied parameter: a dotted key drawn uniformly in `[lo, hi]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vary {
    /// Dotted key, as for `--set`.
    pub key: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Vary {
    /// Parses `key=lo..hi`.
    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        let err = |m: &str| ScenarioError::Override(text.into(), m.into());
        let (key, range) = text.split_once('=').ok_or_else(|| err("expected key=lo..hi"))?;
        let (lo, hi) = range.split_once("..").ok_or_else(|| err("expected a range lo..hi"))?;
        let lo: f64 = lo.trim().parse().map_err(|_| err("lower bound is not a number"))?;
        let hi: f64 = hi.trim().parse().map_err(|_| err("upper bound is not a number"))?;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(err("expected finite bounds with lo <= hi"));
        }
        Ok(Self { key: key.trim().into(), lo, hi })
    }
}

/// The outcome of one sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleOutcome {
    /// Seed of the sample.
    pub seed: u64,
    /// Drawn values, in the order of the varied keys.
    pub values: Vec<f64>,
    /// Smallest footprint clearance, m (∞ with nothing around).
    #[serde(with = "recell_campaign::float")]
    pub min_clearance_m: f64,
    /// Whether the footprints overlapped.
    pub collided: bool,
    /// Whether the goal was reached.
    pub reached_goal: bool,
    /// When, s.
    pub time_to_goal_s: Option<f64>,
    /// Protective stops of the supervisor (0 when it is off).
    pub protective_stops: usize,
    /// Whether the base touched something while moving towards it.
    pub contact_while_approaching: bool,
}

/// How the supervisor's protective stops are distributed over the runs.
#[derive(Debug, Clone, Serialize)]
pub struct StopStatistics {
    /// Whether the scenario's supervisor was on.
    pub supervisor_enabled: bool,
    /// Mean stops per run.
    pub mean: f64,
    /// Most stops in one run.
    pub max: usize,
    /// Fraction of runs with at least one stop.
    pub runs_with_stops_rate: f64,
    /// Runs by number of stops: entry k counts the runs with k stops
    /// (k = 0 … max).
    pub runs_by_count: Vec<usize>,
}

/// Summary of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    /// Scenario name.
    pub scenario: String,
    /// Number of runs.
    pub samples: usize,
    /// Varied parameters.
    pub vary: Vec<Vary>,
    /// Fraction of runs with a clearance violation.
    pub collision_rate: f64,
    /// Wilson 95 % interval of the collision rate.
    pub collision_rate_ci95: [f64; 2],
    /// Fraction of runs that reached the goal.
    pub reached_rate: f64,
    /// Clearance quantiles (min, 5 %, 25 %, 50 %, 75 %, 95 %, max), m.
    pub clearance_quantiles_m: [f64; 7],
    /// Fraction of runs in which the base touched something while moving
    /// towards it (the contacts speed and separation monitoring is for).
    pub approach_contact_rate: f64,
    /// Wilson 95 % interval of that rate.
    pub approach_contact_rate_ci95: [f64; 2],
    /// Protective stops.
    pub protective_stops: StopStatistics,
    /// Time-to-goal quantiles over the runs that reached it (min, 5 %, 25 %,
    /// 50 %, 75 %, 95 %, max), s; NaN when none did.
    pub time_to_goal_quantiles_s: [f64; 7],
    /// Every sample.
    pub outcomes: Vec<SampleOutcome>,
}

/// Wilson score interval at 95 % for `k` successes in `n` trials.
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let denom = 1.0 + z * z / n;
    let center = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    [(center - half).max(0.0), (center + half).min(1.0)]
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() { sorted[i] * (1.0 - f) + sorted[i + 1] * f } else { sorted[i] }
}

/// The TOML value of a drawn number, the one `parse_value` makes of its
/// printed form without printing and parsing it: `{x}` prints an integral
/// value without a fraction, which TOML reads as an integer (so integer
/// keys can be swept), and any other value exactly (shortest round trip),
/// which TOML reads back as `x`. Integral values beyond `i64` (TOML rejects
/// them as integers) still go through the text.
fn drawn_value(x: f64) -> toml::Value {
    const I64_RANGE: f64 = 9_223_372_036_854_775_808.0; // 2^63
    if x.fract() != 0.0 {
        toml::Value::Float(x)
    } else if x.abs() < I64_RANGE {
        toml::Value::Integer(x as i64)
    } else {
        parse_value(&format!("{x}"))
    }
}

/// The tree of one sample: the base overrides, then the drawn values.
pub(crate) fn sample_scenario_tree(
    tree: &toml::Table,
    vary: &[Vary],
    values: &[f64],
) -> Result<toml::Table, ScenarioError> {
    let mut t = tree.clone();
    for (v, x) in vary.iter().zip(values) {
        set_value(&mut t, &v.key, drawn_value(*x))?;
    }
    Ok(t)
}

/// The scenario of one sample: the base overrides, then the drawn values.
fn sample_scenario(tree: &toml::Table, vary: &[Vary], values: &[f64], name: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_tree(sample_scenario_tree(tree, vary, values)?, name)
}

/// Min, 5, 25, 50, 75, 95 % and max of the values (linear interpolation;
/// NaN when empty).
pub(crate) fn quantiles7(values: &[f64]) -> [f64; 7] {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    v.sort_by(f64::total_cmp);
    [0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0].map(|q| quantile(&v, q))
}

/// A sweep ready to run: the scenario's tree with the fixed overrides, the
/// varied keys (checked once), and what the summary needs of the scenario.
#[derive(Debug, Clone)]
pub struct Prepared {
    tree: toml::Table,
    vary: Vec<Vary>,
    source_name: String,
    dir: Option<std::path::PathBuf>,
    /// The scenario's own name.
    pub scenario: String,
    /// Whether its supervisor is on.
    pub supervisor_enabled: bool,
    /// The scenario with the fixed overrides alone (what a sample without
    /// varied keys runs).
    base: Scenario,
}

impl Prepared {
    /// Applies `overrides` to `source` and checks every varied key once.
    pub fn new(source: &Source, overrides: &[String], vary: &[Vary]) -> Result<Self, ScenarioError> {
        let tree = source.tree(overrides)?;
        let first = vary.iter().map(|v| v.lo).collect::<Vec<_>>();
        let checked = sample_scenario(&tree, vary, &first, &source.name)?;
        let base = Scenario::from_tree(tree.clone(), &source.name)?;
        Ok(Self {
            tree,
            vary: vary.to_vec(),
            source_name: source.name.clone(),
            dir: source.dir.clone(),
            scenario: checked.name,
            supervisor_enabled: checked.supervisor.enabled,
            base,
        })
    }

    /// The varied keys.
    pub fn vary(&self) -> &[Vary] {
        &self.vary
    }

    /// The folder of the scenario's file (for the files it names), if it came from one.
    pub fn dir(&self) -> Option<&std::path::Path> {
        self.dir.as_deref()
    }

    /// The seed and the drawn values of sample `i` of a sweep seeded with
    /// `seed`: seed `seed + i`, values drawn uniformly from a stream of that
    /// seed alone, so any shard draws the same sample.
    pub fn draw(&self, seed: u64, i: usize) -> (u64, Vec<f64>) {
        let s = seed.wrapping_add(i as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(s ^ 0x5eed_5eed);
        let values = self.vary.iter().map(|v| if v.hi > v.lo { rng.random_range(v.lo..=v.hi) } else { v.lo }).collect();
        (s, values)
    }

    /// The scenario of one sample with the varied keys at `values`.
    pub fn scenario_at(&self, values: &[f64]) -> Result<Scenario, ScenarioError> {
        if self.vary.is_empty() {
            return Ok(self.base.clone());
        }
        sample_scenario(&self.tree, &self.vary, values, &self.source_name)
    }

    /// Runs one sample: the varied keys at `values`, noise seeded with `seed`.
    pub fn run_at(&self, seed: u64, values: Vec<f64>) -> Result<SampleOutcome, ScenarioError> {
        let scenario = self.scenario_at(&values)?;
        let m = World::new(scenario, self.dir.as_deref())?.run(RunOptions { seed, record: false }).metrics;
        Ok(SampleOutcome {
            seed,
            values,
            min_clearance_m: m.min_clearance_m,
            collided: m.clearance_violated,
            reached_goal: m.reached_goal,
            time_to_goal_s: m.time_to_goal_s,
            protective_stops: m.protective_stops,
            contact_while_approaching: m.contact_while_approaching,
        })
    }

    /// Runs the samples `range` of a sweep seeded with `seed` in parallel,
    /// in index order; `on_done` is called after each run.
    pub fn run_samples(
        &self,
        seed: u64,
        range: std::ops::Range<usize>,
        on_done: &(dyn Fn() + Sync),
    ) -> Result<Vec<SampleOutcome>, ScenarioError> {
        range
            .into_par_iter()
            .map(|i| {
                let (s, values) = self.draw(seed, i);
                let o = self.run_at(s, values);
                on_done();
                o
            })
            .collect()
    }

    /// The summary of the outcomes of a sweep, in index order.
    pub fn summarise(&self, outcomes: Vec<SampleOutcome>) -> SweepReport {
        summarise(&self.scenario, self.supervisor_enabled, &self.vary, outcomes)
    }
}

/// Runs `samples` runs of `source` with `overrides` and `vary`, seeds
/// `seed, seed + 1, …`; `on_done` is called after each run (for a progress bar).
pub fn sweep(
    source: &Source,
    overrides: &[String],
    vary: &[Vary],
    samples: usize,
    seed: u64,
    on_done: &(dyn Fn() + Sync),
) -> Result<SweepReport, ScenarioError> {
    let prepared = Prepared::new(source, overrides, vary)?;
    let outcomes = prepared.run_samples(seed, 0..samples, on_done)?;
    Ok(prepared.summarise(outcomes))
}

/// The summary of a sweep's outcomes (in index order): a function of the
/// rows alone, so merged shards give what one run gives.
pub fn summarise(scenario: &str, supervisor_enabled: bool, vary: &[Vary], outcomes: Vec<SampleOutcome>) -> SweepReport {
    let n = outcomes.len();
    let k = outcomes.iter().filter(|o| o.collided).count();
    let mut clear: Vec<f64> = outcomes.iter().map(|o| o.min_clearance_m).collect();
    clear.sort_by(f64::total_cmp);
    let levels = [0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0];
    let qs = levels.map(|q| quantile(&clear, q));
    let mut times: Vec<f64> = outcomes.iter().filter_map(|o| o.time_to_goal_s).collect();
    times.sort_by(f64::total_cmp);
    let approach = outcomes.iter().filter(|o| o.contact_while_approaching).count();
    let stops: usize = outcomes.iter().map(|o| o.protective_stops).sum();
    let rate = |k: usize| if n > 0 { k as f64 / n as f64 } else { 0.0 };
    SweepReport {
        scenario: scenario.into(),
        samples: n,
        vary: vary.to_vec(),
        collision_rate: rate(k),
        collision_rate_ci95: wilson95(k, n),
        reached_rate: rate(outcomes.iter().filter(|o| o.reached_goal).count()),
        clearance_quantiles_m: qs,
        approach_contact_rate: rate(approach),
        approach_contact_rate_ci95: wilson95(approach, n),
        protective_stops: StopStatistics {
            supervisor_enabled,
            mean: rate(stops),
            max: outcomes.iter().map(|o| o.protective_stops).max().unwrap_or(0),
            runs_with_stops_rate: rate(outcomes.iter().filter(|o| o.protective_stops > 0).count()),
            runs_by_count: {
                let max = outcomes.iter().map(|o| o.protective_stops).max().unwrap_or(0);
                let mut counts = vec![0; max + 1];
                for o in &outcomes {
                    counts[o.protective_stops] += 1;
                }
                counts
            },
        },
        time_to_goal_quantiles_s: levels.map(|q| quantile(&times, q)),
        outcomes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_brackets_the_rate() {
        let [lo, hi] = wilson95(5, 100);
        assert!(lo < 0.05 && hi > 0.05 && lo > 0.0);
        assert_eq!(wilson95(0, 10)[0], 0.0);
    }

    /// A drawn number becomes the TOML value its printed form parses to.
    #[test]
    fn drawn_values_are_what_their_text_parses_to() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut xs: Vec<f64> =
            (0..2000).map(|_| rng.random_range(-1e3..1e3) * 10f64.powi(rng.random_range(-12..12))).collect();
        xs.extend([0.0, -0.0, 1.0, -3.0, 30.0, 0.1, 1e15, 1e16 + 2.0, 9.3e18, -9.3e18, 1e300, 5e-324]);
        for x in xs {
            assert_eq!(drawn_value(x), parse_value(&format!("{x}")), "{x}");
        }
    }

    #[test]
    fn sweep_is_deterministic_and_counts_collisions() {
        let src = Source::find("tiago-person-3").unwrap();
        let vary = vec![Vary::parse("people.0.walk.speed_m_s=0.3..0.9").unwrap()];
        let a = sweep(&src, &["duration_s=20".into()], &vary, 8, 1, &|| {}).unwrap();
        let b = sweep(&src, &["duration_s=20".into()], &vary, 8, 1, &|| {}).unwrap();
        assert_eq!(a.samples, 8);
        assert_eq!(a.clearance_quantiles_m, b.clearance_quantiles_m);
        // Without the attractor the person walking at the base collides.
        assert!(a.collision_rate > 0.5, "{}", a.collision_rate);
        assert!(Vary::parse("x=2..1").is_err() && Vary::parse("x=a..1").is_err());
        assert!(sweep(&src, &[], &[Vary::parse("people.9.radius_m=0..1").unwrap()], 2, 0, &|| {}).is_err());
    }
}
