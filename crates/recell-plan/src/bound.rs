//! Lower bounds on the makespan of every feasible schedule.
//!
//! * **Critical path**: each task needs at least its shortest duration over
//!   the kinds present; the first task on any path needs at least the
//!   cheapest arrival of a capable agent (travel from its start zone plus
//!   picking up the tool). The longest such path bounds the makespan.
//! * **Load**: with H humans and R robots, the work assigned to humans is at
//!   most H·T and to robots at most R·T. The smallest T for which the linear
//!   relaxation (tasks split fractionally between kinds) fits is a bound;
//!   for a fixed T it is a fractional knapsack, solved greedily, and T is
//!   found by bisection.
//! * **Zone**: in one zone, human intervals and robot intervals never overlap,
//!   so the zone is busy for at least Σ min(d_h/H, d_r/R) over its tasks,
//!   starting no earlier than the smallest head (earliest start) and followed
//!   by at least the smallest tail (remaining path) of its tasks.

use serde::Serialize;

use crate::model::{AgentKind, Instance};

/// The bound and its parts, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LowerBound {
    /// Longest path of shortest durations, with the cheapest first arrival.
    pub critical_path_s: f64,
    /// Linear relaxation of the per-kind work.
    pub load_s: f64,
    /// Busiest zone with its head and tail.
    pub zone_s: f64,
    /// The maximum of the three.
    pub value_s: f64,
}

/// Computes the three bounds.
pub fn lower_bound(inst: &Instance) -> LowerBound {
    let n = inst.tasks.len();
    let counts = [inst.agents_of_kind(AgentKind::Human), inst.agents_of_kind(AgentKind::Robot)];
    let dur = |i: usize, k: usize| -> Option<f64> {
        if counts[k] == 0 { None } else { inst.tasks[i].modes[k].map(|m| m.duration_s) }
    };
    let min_dur: Vec<f64> = (0..n).map(|i| (0..2).filter_map(|k| dur(i, k)).fold(f64::INFINITY, f64::min)).collect();
    // Earliest arrival of any capable agent at the task, tool in hand.
    let arrival: Vec<f64> = (0..n)
        .map(|i| {
            let t = &inst.tasks[i];
            inst.agents
                .iter()
                .enumerate()
                .filter(|(_, a)| t.modes[a.kind.index()].is_some())
                .map(|(a, ag)| inst.travel_s(a, ag.start_zone, t.zone) + ag.tool_change_s)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    // Heads (earliest start) and tails (work after the end) along precedence.
    let order = inst.topological_order();
    let mut head = vec![0.0; n];
    for &i in order {
        let from_preds = inst.tasks[i].predecessors.iter().map(|&p| head[p] + min_dur[p]).fold(0.0, f64::max);
        head[i] = from_preds.max(arrival[i]);
    }
    let mut tail = vec![0.0; n];
    for &i in order.iter().rev() {
        tail[i] = inst.successors(i).iter().map(|&s| min_dur[s] + tail[s]).fold(0.0, f64::max);
    }
    let critical_path_s = (0..n).map(|i| head[i] + min_dur[i] + tail[i]).fold(0.0, f64::max);

    let load_s = load_bound(inst, &counts);

    let mut zone_s: f64 = 0.0;
    for z in 0..inst.zones.len() {
        let tasks: Vec<usize> = (0..n).filter(|&i| inst.tasks[i].zone == z).collect();
        if tasks.is_empty() {
            continue;
        }
        let work: f64 = tasks
            .iter()
            .map(|&i| (0..2).filter_map(|k| dur(i, k).map(|d| d / counts[k] as f64)).fold(f64::INFINITY, f64::min))
            .sum();
        let h = tasks.iter().map(|&i| head[i]).fold(f64::INFINITY, f64::min);
        let t = tasks.iter().map(|&i| tail[i]).fold(f64::INFINITY, f64::min);
        zone_s = zone_s.max(h + work + t);
    }
    LowerBound { critical_path_s, load_s, zone_s, value_s: critical_path_s.max(load_s).max(zone_s) }
}

/// Smallest T such that the tasks, split fractionally, fit H·T of human work
/// and R·T of robot work.
fn load_bound(inst: &Instance, counts: &[usize; 2]) -> f64 {
    let n = inst.tasks.len();
    let (h, r) = (counts[0] as f64, counts[1] as f64);
    // Fixed work: tasks only one present kind can do.
    let mut human_only = 0.0;
    let mut robot_only = 0.0;
    // Flexible tasks: (human duration, robot duration).
    let mut flex: Vec<(f64, f64)> = Vec::new();
    for i in 0..n {
        let m = &inst.tasks[i].modes;
        let dh = if counts[0] > 0 { m[0].map(|x| x.duration_s) } else { None };
        let dr = if counts[1] > 0 { m[1].map(|x| x.duration_s) } else { None };
        match (dh, dr) {
            (Some(a), Some(b)) => flex.push((a, b)),
            (Some(a), None) => human_only += a,
            (None, Some(b)) => robot_only += b,
            (None, None) => {}
        }
    }
    // Give robots the tasks with the largest human-time saved per robot second first.
    flex.sort_by(|x, y| (y.0 / y.1.max(1e-12)).total_cmp(&(x.0 / x.1.max(1e-12))));
    let fits = |t: f64| -> bool {
        let mut robot_cap = if r > 0.0 { r * t - robot_only } else { 0.0 };
        if robot_cap < -1e-9 {
            return false;
        }
        let mut human_work = human_only;
        for &(dh, dr) in &flex {
            if robot_cap >= dr {
                robot_cap -= dr;
            } else {
                let frac = if dr > 0.0 { (robot_cap / dr).max(0.0) } else { 1.0 };
                robot_cap = 0.0;
                human_work += (1.0 - frac) * dh;
            }
        }
        if h > 0.0 { human_work <= h * t + 1e-9 } else { human_work <= 1e-9 }
    };
    let total: f64 = human_only + robot_only + flex.iter().map(|f| f.0.max(f.1)).sum::<f64>();
    let (mut lo, mut hi) = (0.0, total.max(1e-9));
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if fits(mid) { hi = mid } else { lo = mid }
    }
    lo
}
