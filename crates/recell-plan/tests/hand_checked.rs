//! A five-task instance small enough to solve by hand, with travel, tool
//! changes, precedence and a zone stop.
//!
//! Zones A (0, 0) and B (2, 0); both agents move at 1 m/s, so A↔B takes 2 s.
//! Operator H starts in A, tool change 2 s; robot R starts in B, tool change 3 s.
//!
//! | task | zone | preds  | human        | robot       |
//! |------|------|--------|--------------|-------------|
//! | T1   | A    | –      | 10 s, hand   | –           |
//! | T2   | B    | –      | 6 s, hand    | 8 s, grip   |
//! | T3   | A    | T1     | 5 s, wrench  | 6 s, grip   |
//! | T4   | B    | T2     | –            | 4 s, grip   |
//! | T5   | A    | T4     | 3 s, hand    | 3 s, grip   |
//!
//! By hand: T1 is human-only; H picks up the hand tool (2 s) and does it in
//! [2, 12]. R picks up the gripper (3 s) and does T2 in [3, 11], then T4 in
//! [11, 15]. T3: H changes to the wrench (2 s) → [14, 19]; R could only start
//! it at 15 + 2 = 17 and end at 23. T5: R arrives in A at 17 but H works in A
//! until 19, so R is stopped 2 s and does T5 in [19, 22]; H would need a tool
//! change and end at 24. Makespan 22.
//!
//! Nothing does better: if R does T3 it cannot also do T2 and T4 (T4 is
//! robot-only, T2 by H delays T1 or T4) before 24; if T5 goes before T3 in
//! zone A, T3 (by H) ends at 25 or later. So 22 is optimal.

use recell_plan::sgs::Builder;
use recell_plan::{AgentKind, AgentSpec, CellSpec, Instance, ModeSpec, OptimizeOptions, TaskSpec, ZoneSpec};
use recell_plan::{lower_bound, optimize, random_search, validate};

fn mode(d: f64, tool: &str) -> Option<ModeSpec> {
    Some(ModeSpec { duration_s: d, tool: tool.into() })
}

fn task(id: &str, zone: &str, preds: &[&str], human: Option<ModeSpec>, robot: Option<ModeSpec>) -> TaskSpec {
    TaskSpec {
        id: id.into(),
        description: String::new(),
        zone: zone.into(),
        predecessors: preds.iter().map(|p| p.to_string()).collect(),
        human,
        robot,
        na: None,
        taa: None,
    }
}

fn five_tasks() -> Instance {
    let tasks = vec![
        task("T1", "A", &[], mode(10.0, "hand"), None),
        task("T2", "B", &[], mode(6.0, "hand"), mode(8.0, "grip")),
        task("T3", "A", &["T1"], mode(5.0, "wrench"), mode(6.0, "grip")),
        task("T4", "B", &["T2"], None, mode(4.0, "grip")),
        task("T5", "A", &["T4"], mode(3.0, "hand"), mode(3.0, "grip")),
    ];
    let zone = |id: &str, x: f64| ZoneSpec { id: id.into(), x_m: Some(x), y_m: Some(0.0), z_m: None };
    let cell = CellSpec {
        zones: vec![zone("A", 0.0), zone("B", 2.0)],
        agents: vec![
            AgentSpec {
                id: "H".into(),
                kind: AgentKind::Human,
                start_zone: "A".into(),
                speed_m_per_s: 1.0,
                tool_change_s: 2.0,
            },
            AgentSpec {
                id: "R".into(),
                kind: AgentKind::Robot,
                start_zone: "B".into(),
                speed_m_per_s: 1.0,
                tool_change_s: 3.0,
            },
        ],
        travel_time_s: None,
    };
    Instance::new(&tasks, &cell).unwrap()
}

/// Every topological order × every capable assignment, decoded.
fn brute_force(inst: &Instance) -> f64 {
    fn orders(inst: &Instance, prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        let n = inst.tasks.len();
        if prefix.len() == n {
            out.push(prefix.clone());
            return;
        }
        for t in 0..n {
            if !prefix.contains(&t) && inst.tasks[t].predecessors.iter().all(|p| prefix.contains(p)) {
                prefix.push(t);
                orders(inst, prefix, out);
                prefix.pop();
            }
        }
    }
    let mut all = Vec::new();
    orders(inst, &mut Vec::new(), &mut all);
    let n = inst.tasks.len();
    let mut best = f64::INFINITY;
    let mut b = Builder::new(inst);
    for order in &all {
        for code in 0..(1usize << n) {
            let assignment: Vec<usize> = (0..n).map(|t| (code >> t) & 1).collect();
            if (0..n).any(|t| inst.mode(t, assignment[t]).is_none()) {
                continue;
            }
            best = best.min(b.decode(inst, order, &assignment));
        }
    }
    best
}

#[test]
fn hand_schedule_is_reproduced_by_the_builder() {
    let inst = five_tasks();
    let (h, r) = (0, 1);
    let mut b = Builder::new(&inst);
    let order = [0, 1, 3, 2, 4]; // T1 T2 T4 T3 T5
    let assignment = [h, r, h, r, r];
    assert_eq!(b.decode(&inst, &order, &assignment), 22.0);
    let s = b.schedule(&inst);
    validate(&inst, &s).unwrap();
    let times = |a: usize| s.agents[a].tasks.iter().map(|t| (t.task, t.start_s, t.end_s)).collect::<Vec<_>>();
    assert_eq!(times(h), vec![(0, 2.0, 12.0), (2, 14.0, 19.0)]);
    assert_eq!(times(r), vec![(1, 3.0, 11.0), (3, 11.0, 15.0), (4, 19.0, 22.0)]);
    let t5 = s.agents[r].tasks[2];
    assert_eq!((t5.travel_s, t5.tool_change_s, t5.wait_s, t5.blocked_s), (2.0, 0.0, 0.0, 2.0));
    let t3 = s.agents[h].tasks[1];
    assert_eq!((t3.travel_s, t3.tool_change_s, t3.wait_s, t3.blocked_s), (0.0, 2.0, 0.0, 0.0));
    let totals = s.totals(r);
    assert_eq!((totals.busy_s, totals.blocked_s, totals.tool_change_s, totals.travel_s), (15.0, 2.0, 3.0, 2.0));
}

#[test]
fn optimum_is_22_s_and_every_solver_respects_it() {
    let inst = five_tasks();
    assert_eq!(brute_force(&inst), 22.0);
    let lb = lower_bound(&inst);
    assert!(lb.value_s <= 22.0 + 1e-9, "{lb:?}");
    // Critical path T1 → T3 → … : 2 (tool) + 10 + 5 = 17 at least.
    assert!(lb.critical_path_s >= 17.0 - 1e-9, "{lb:?}");
    let opts = OptimizeOptions { seed: 3, chains: 2, initial_runs: 20, iterations: 2_000, time_limit: None };
    let opt = optimize(&inst, &opts);
    validate(&inst, &opt.best).unwrap();
    assert_eq!(opt.best.makespan_s, 22.0);
    let rnd = random_search(&inst, 500, 3, &|_| {});
    validate(&inst, &rnd.best).unwrap();
    assert!(rnd.best.makespan_s >= 22.0);
    assert!(rnd.makespans_s.iter().all(|&m| m >= 22.0));
}

#[test]
fn validator_rejects_broken_versions_of_the_hand_schedule() {
    let inst = five_tasks();
    let mut b = Builder::new(&inst);
    b.decode(&inst, &[0, 1, 3, 2, 4], &[0, 1, 0, 1, 1]);
    let good = b.schedule(&inst);
    // T5 by the robot one second earlier: overlaps the operator's T3 in zone A.
    let mut s = good.clone();
    let t5 = &mut s.agents[1].tasks[2];
    t5.start_s -= 1.0;
    t5.end_s -= 1.0;
    t5.blocked_s -= 1.0;
    let v = validate(&inst, &s).unwrap_err();
    assert!(v.iter().any(|x| matches!(x, recell_plan::Violation::ZoneOverlap { .. })), "{v:?}");
    // T3 before T1 ends.
    let mut s = good.clone();
    let t3 = &mut s.agents[0].tasks[1];
    t3.start_s = 11.0;
    t3.end_s = 16.0;
    let v = validate(&inst, &s).unwrap_err();
    assert!(v.iter().any(|x| matches!(x, recell_plan::Violation::Precedence { .. })), "{v:?}");
    // T4 moved to the operator, who cannot do it.
    let mut s = good.clone();
    let t4 = s.agents[1].tasks.remove(1);
    s.agents[0].tasks.push(t4);
    let v = validate(&inst, &s).unwrap_err();
    assert!(v.iter().any(|x| matches!(x, recell_plan::Violation::Incapable { .. })), "{v:?}");
    // No tool pick-up before the first task.
    let mut s = good.clone();
    s.agents[0].tasks[0].tool_change_s = 0.0;
    assert!(validate(&inst, &s).is_err());
    // A task dropped.
    let mut s = good;
    s.agents[1].tasks.pop();
    s.makespan_s = 19.0;
    let v = validate(&inst, &s).unwrap_err();
    assert!(v.iter().any(|x| matches!(x, recell_plan::Violation::TaskCount { .. })), "{v:?}");
}
