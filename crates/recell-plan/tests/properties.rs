//! Property tests on random synthetic instances: every produced schedule
//! passes the independent validator, the bound holds, and the optimiser is
//! never worse than the random method with the same budget.

use proptest::prelude::*;
use recell_plan::generate::{SyntheticSpec, synthetic};
use recell_plan::{Instance, OptimizeOptions, lower_bound, optimize, random_search, validate};

fn instance(tasks: usize, zones: usize, humans: usize, robots: usize, seed: u64) -> Instance {
    let mut spec = SyntheticSpec::new(tasks, humans, robots, seed);
    spec.zones = zones;
    let (t, c) = synthetic(&spec);
    Instance::new(&t, &c).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_and_optimised_schedules_are_valid(
        tasks in 1usize..40, zones in 1usize..6, humans in 0usize..3, robots in 0usize..3, seed in 0u64..1000,
    ) {
        prop_assume!(humans + robots > 0);
        let inst = instance(tasks, zones, humans, robots, seed);
        let lb = lower_bound(&inst).value_s;
        let rnd = random_search(&inst, 50, seed, &|_| {});
        prop_assert!(validate(&inst, &rnd.best).is_ok(), "{:?}", validate(&inst, &rnd.best));
        prop_assert!(rnd.best.makespan_s >= lb - 1e-6);
        let opts = OptimizeOptions { seed, chains: 1, initial_runs: 10, iterations: 500, time_limit: None };
        let opt = optimize(&inst, &opts);
        prop_assert!(validate(&inst, &opt.best).is_ok(), "{:?}", validate(&inst, &opt.best));
        prop_assert!(opt.best.makespan_s >= lb - 1e-6);
        prop_assert_eq!(opt.best.agents.iter().map(|a| a.tasks.len()).sum::<usize>(), inst.tasks.len());
    }

    #[test]
    fn validator_catches_a_task_moved_earlier(tasks in 2usize..30, seed in 0u64..1000, pick in 0usize..1000) {
        let inst = instance(tasks, 3, 1, 1, seed);
        let mut s = random_search(&inst, 5, seed, &|_| {}).best;
        let (a, k) = {
            let all: Vec<(usize, usize)> =
                s.agents.iter().enumerate().flat_map(|(a, x)| (0..x.tasks.len()).map(move |k| (a, k))).collect();
            all[pick % all.len()]
        };
        let t = &mut s.agents[a].tasks[k];
        // Start 1 s before it may: eats into travel/tool time, which the accounting must catch.
        t.start_s -= t.travel_s + t.tool_change_s + t.wait_s + t.blocked_s + 1.0;
        t.end_s = t.start_s + (t.end_s - t.start_s);
        prop_assert!(validate(&inst, &s).is_err());
    }
}

#[test]
fn optimiser_never_worse_than_random_with_the_same_budget() {
    for seed in 0..12 {
        let inst = instance(30 + 5 * seed as usize, 4, 1 + seed as usize % 2, 1 + seed as usize % 3, seed);
        let opts = OptimizeOptions { seed, chains: 2, initial_runs: 200, iterations: 3_000, time_limit: None };
        let opt = optimize(&inst, &opts);
        let rnd = random_search(&inst, opts.evaluations(), seed, &|_| {});
        assert!(
            opt.best.makespan_s <= rnd.best.makespan_s + 1e-9,
            "seed {seed}: optimiser {} > random {}",
            opt.best.makespan_s,
            rnd.best.makespan_s
        );
    }
}

#[test]
fn large_synthetic_team_instances_solve() {
    let inst = instance(1000, 40, 3, 4, 11);
    let rnd = random_search(&inst, 20, 11, &|_| {});
    validate(&inst, &rnd.best).unwrap();
    let opts = OptimizeOptions { seed: 11, chains: 2, initial_runs: 5, iterations: 300, time_limit: None };
    let opt = optimize(&inst, &opts);
    validate(&inst, &opt.best).unwrap();
    assert!(opt.best.makespan_s >= opt.lower_bound.value_s);
}
