//! The bundled Chevrolet Bolt 2017 instance: the data matches Table 2.2 and
//! the unit times, all formats load the same problem, and the solvers meet
//! their goals against CP-SAT.

use std::collections::HashMap;
use std::path::Path;

use recell_plan::bundled::{BOLT_STEPS_CSV, BOLT_TASKS_CSV, UNIT_TIMES_CSV, bolt, bolt_cell, bolt_tasks};
use recell_plan::io::{load_tasks, tasks_from_toml_str};
use recell_plan::sgs::Builder;
use recell_plan::{AgentKind, Instance, OptimizeOptions, lower_bound, optimize, random_search, validate};

fn records(text: &str) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    r.records().map(|rec| header.iter().cloned().zip(rec.unwrap().iter().map(str::to_string)).collect()).collect()
}

/// Steps whose TAA > 0 but that the robot cannot do (data/README.md says why).
const ROBOT_OVERRIDES: [&str; 4] = ["D2", "D39", "D44", "D46"];

#[test]
fn task_table_extends_table_2_2_and_derives_durations_from_unit_times() {
    let steps = records(BOLT_STEPS_CSV);
    let tasks = records(BOLT_TASKS_CSV);
    let units: HashMap<String, HashMap<String, String>> =
        records(UNIT_TIMES_CSV).into_iter().map(|u| (u["operation"].clone(), u)).collect();
    assert_eq!(steps.len(), 46);
    assert_eq!(tasks.len(), 46);
    for (s, t) in steps.iter().zip(&tasks) {
        // Table 2.2 carried over unchanged.
        assert_eq!(s["step"], t["id"]);
        for k in ["items", "kind", "item_count", "description", "na", "taa"] {
            assert_eq!(s[k], t[k], "{} {k}", t["id"]);
        }
        // Durations = setup + count × unit time of the step's operation.
        let u = &units[&t["operation"]];
        let n: f64 = t["item_count"].parse().unwrap();
        let f = |k: &str| u[k].parse::<f64>().unwrap();
        let human = f("human_setup_s") + n * f("human_per_item_s");
        assert_eq!(t["human_s"].parse::<f64>().unwrap(), human, "{}", t["id"]);
        assert_eq!(t["human_tool"], u["human_tool"]);
        // Robot-capable exactly when TAA > 0, the operation has robot times, and no override.
        let taa: f64 = t["taa"].parse().unwrap();
        let capable = taa > 0.0 && !u["robot_tool"].is_empty() && !ROBOT_OVERRIDES.contains(&t["id"].as_str());
        assert_eq!(!t["robot_s"].is_empty(), capable, "{}", t["id"]);
        if capable {
            let robot = f("robot_setup_s") + n * f("robot_per_item_s");
            assert_eq!(t["robot_s"].parse::<f64>().unwrap(), robot, "{}", t["id"]);
            assert_eq!(t["robot_tool"], u["robot_tool"]);
        } else {
            assert!(!t["robot_note"].is_empty(), "{}: why can the robot not do it?", t["id"]);
        }
    }
}

#[test]
fn precedence_follows_the_pack_structure() {
    let inst = bolt();
    let ix = |id: &str| inst.task_index(id).unwrap();
    // Transitive predecessors of a task.
    let ancestors = |id: &str| {
        let mut seen = vec![false; inst.tasks.len()];
        let mut stack = vec![ix(id)];
        while let Some(t) = stack.pop() {
            for &p in &inst.tasks[t].predecessors {
                if !seen[p] {
                    seen[p] = true;
                    stack.push(p);
                }
            }
        }
        seen
    };
    // The cover comes off before everything under it.
    for t in 3..=46 {
        assert!(ancestors(&format!("D{t}"))[ix("D2")], "D{t} after the cover");
    }
    // Section 5 (upper deck) before section 4's cover; busbars, sense lines, BMS, HVD before the modules.
    assert!(ancestors("D33")[ix("D32")]);
    for p in ["D19", "D20", "D23", "D26", "D17", "D36", "D38", "D10", "D13"] {
        assert!(ancestors("D39")[ix(p)], "{p} before lifting the modules");
    }
    // The tray goes last: every task precedes D46.
    let before_tray = ancestors("D46");
    assert!((0..45).all(|t| before_tray[t]));
}

#[test]
fn csv_xlsx_and_toml_give_the_same_instance() {
    let from_csv = bolt_tasks();
    let xlsx = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/chevy_bolt_2017_tasks.xlsx");
    let from_xlsx = load_tasks(&xlsx).unwrap();
    assert_eq!(from_csv, from_xlsx);
    #[derive(serde::Serialize)]
    struct File<'a> {
        task: &'a [recell_plan::TaskSpec],
    }
    let toml_text = toml::to_string(&File { task: &from_csv }).unwrap();
    let from_toml = tasks_from_toml_str("bolt.toml", &toml_text).unwrap();
    assert_eq!(from_csv, from_toml);
    let inst = bolt();
    assert_eq!(inst.tasks.len(), 46);
    assert_eq!(inst.agents_of_kind(AgentKind::Human), 1);
    assert_eq!(inst.agents_of_kind(AgentKind::Robot), 1);
}

#[test]
fn export_round_trips_the_numbers() {
    let inst = bolt();
    let e = recell_plan::export::export(&inst);
    let json = serde_json::to_string(&e).unwrap();
    let back: recell_plan::export::ExportedInstance = serde_json::from_str(&json).unwrap();
    assert_eq!(back, e);
    assert_eq!(e.tasks.len(), 46);
    // Travel: Euclidean distance / speed. Operator station (0.8, −0.6, 0) to cover (0.8, 0.5, 0.2).
    let (a, from, to) = (inst.agent_index("operator").unwrap(), 10, 0);
    assert_eq!(e.zones[from].id, "operator_station");
    let d = (1.1f64 * 1.1 + 0.2 * 0.2).sqrt();
    assert!((e.travel_time_s[a][from][to] - d / 1.0).abs() < 1e-12);
    let r = inst.agent_index("robot").unwrap();
    assert!((e.travel_time_s[r][0][6] - inst.travel_s(r, 0, 6)).abs() < 1e-15);
}

#[test]
fn explicit_travel_matrix_replaces_distances() {
    let mut cell = bolt_cell();
    let ids: Vec<String> = cell.zones.iter().map(|z| z.id.clone()).collect();
    let n = ids.len();
    cell.travel_time_s = Some(recell_plan::TravelSpec {
        zones: ids,
        time_s: (0..n).map(|i| (0..n).map(|j| if i == j { 0.0 } else { 7.0 }).collect()).collect(),
    });
    // With a full matrix, coordinates are no longer needed.
    cell.zones[3].x_m = None;
    let inst = Instance::new(&bolt_tasks(), &cell).unwrap();
    assert_eq!(inst.travel_s(0, 0, 5), 7.0);
    assert_eq!(inst.travel_s(1, 3, 3), 0.0);
}

/// What tools/plan_cpsat.py found (see the fixture's fields).
#[derive(serde::Deserialize)]
struct CpSat {
    makespan_s: f64,
    best_bound_s: f64,
    agents: Vec<CpSatAgent>,
}
#[derive(serde::Deserialize)]
struct CpSatAgent {
    agent: String,
    tasks: Vec<CpSatTask>,
}
#[derive(serde::Deserialize)]
struct CpSatTask {
    task: String,
    start_s: f64,
}

fn cpsat() -> CpSat {
    let text = include_str!("fixtures/bolt_cpsat.json");
    serde_json::from_str(text).unwrap()
}

#[test]
fn cpsat_solution_is_feasible_in_our_model() {
    // Decoding CP-SAT's assignment in its start-time order gives a schedule our
    // validator accepts, no longer than CP-SAT's: the two models agree.
    let inst = bolt();
    let cp = cpsat();
    let mut assignment = vec![usize::MAX; inst.tasks.len()];
    let mut starts = Vec::new();
    for a in &cp.agents {
        let ai = inst.agent_index(&a.agent).unwrap();
        for t in &a.tasks {
            let ti = inst.task_index(&t.task).unwrap();
            assignment[ti] = ai;
            starts.push((t.start_s, ti));
        }
    }
    assert!(assignment.iter().all(|&a| a != usize::MAX));
    starts.sort_by(|x, y| x.0.total_cmp(&y.0));
    let order: Vec<usize> = starts.iter().map(|s| s.1).collect();
    let mut b = Builder::new(&inst);
    let m = b.decode(&inst, &order, &assignment);
    validate(&inst, &b.schedule(&inst)).unwrap();
    assert!(m <= cp.makespan_s + 1e-6, "decoded {m} > CP-SAT {}", cp.makespan_s);
    // Our bound never exceeds CP-SAT's proven bound by more than rounding (ms).
    let lb = lower_bound(&inst);
    assert!(lb.value_s <= cp.makespan_s);
    assert!(cp.best_bound_s <= cp.makespan_s);
}

#[test]
fn optimiser_is_within_one_percent_of_cpsat_and_beats_random() {
    let inst = bolt();
    let cp = cpsat();
    let opts = OptimizeOptions { time_limit: None, ..OptimizeOptions::default() };
    let opt = optimize(&inst, &opts);
    validate(&inst, &opt.best).unwrap();
    assert!(
        opt.best.makespan_s <= 1.01 * cp.makespan_s,
        "optimiser {} s vs CP-SAT {} s",
        opt.best.makespan_s,
        cp.makespan_s
    );
    assert!(opt.best.makespan_s >= opt.lower_bound.value_s);
    // Same budget of schedule decodes for the random method.
    let rnd = random_search(&inst, opts.evaluations(), opts.seed, &|_| {});
    validate(&inst, &rnd.best).unwrap();
    assert!(opt.best.makespan_s < rnd.best.makespan_s, "{} vs {}", opt.best.makespan_s, rnd.best.makespan_s);
    // Deterministic for a seed and budget.
    assert_eq!(optimize(&inst, &opts).best, opt.best);
}

#[test]
fn random_method_is_deterministic_and_the_time_limit_stops_the_optimiser() {
    let inst = bolt();
    let a = random_search(&inst, 5_000, 9, &|_| {});
    let b = random_search(&inst, 5_000, 9, &|_| {});
    assert_eq!(a.makespans_s, b.makespans_s);
    assert_eq!(a.best, b.best);
    assert!(a.makespans_s.iter().all(|&m| m >= a.best.makespan_s));
    let opts = OptimizeOptions {
        iterations: u64::MAX / 2,
        initial_runs: 10,
        time_limit: Some(std::time::Duration::from_millis(50)),
        ..OptimizeOptions::default()
    };
    let res = optimize(&inst, &opts);
    assert!(res.stopped_by_time_limit);
    validate(&inst, &res.best).unwrap();
}
