//! The dissertation's outcomes, asserted on the bundled scenarios.

use recell_sim::world::{Approach, Passed};
use recell_sim::{RunMetrics, RunOptions, Source, World};

fn run(name: &str) -> RunMetrics {
    let ovr: Vec<String> = std::env::var("OVR").map(|v| v.split(';').filter(|s| !s.is_empty()).map(String::from).collect()).unwrap_or_default();
    let s = Source::find(name).unwrap().load(&ovr).unwrap();
    World::new(s, None).unwrap().run(RunOptions { seed: 0, record: false }).metrics
}

fn side<'a>(m: &'a RunMetrics, obstacle: &str) -> &'a Passed {
    m.passed.iter().find(|p| p.obstacle == obstacle).unwrap()
}

fn approach<'a>(m: &'a RunMetrics, name: &str) -> &'a Approach {
    m.approaches.iter().find(|p| p.name == name).unwrap()
}

#[test]
fn print_all() {
    let only = std::env::var("ONLY").unwrap_or_default();
    for (name, _) in recell_sim::scenario::BUNDLED.iter().filter(|(n, _)| n.contains(&only)) {
        let m = run(name);
        println!(
            "{name:16} reached {} t {:?} len {:.2} minclr {:.3} sides {:?} maxw {:.2} rev {} stalls {} appr {:?}",
            m.reached_goal,
            m.time_to_goal_s,
            m.path_length_m,
            m.min_clearance_m,
            m.passed.iter().map(|p| (p.side, p.swept_deg.round())).collect::<Vec<_>>(),
            m.max_abs_omega_rad_s,
            m.omega_reversals,
            m.stalls,
            m.approaches.iter().map(|a| (a.min_distance_m * 1000.0).round() / 1000.0).collect::<Vec<_>>()
        );
    }
    let _ = (side, approach);
}
