//! Synthetic packs and cells for scale tests (the dissertation's future work:
//! teams of robots and operators on larger packs).
//!
//! A pack of `tasks` tasks in `layers` precedence layers (a cover on top,
//! modules below): each task of layer l > 0 has one to three predecessors in
//! layer l − 1 and, with probability 1/4, one more in layer l − 2. Zones lie on
//! a grid over a pack of 1.6 m × 1.0 m scaled with the zone count; each task
//! gets a zone near the zone of its first predecessor (disassembly works
//! locally). Durations: human 10–120 s, robot 1.2–2.0 × the human time; a task is
//! robot-capable with probability `robot_share`, a few tasks are robot-only.
//! Tools come from four per kind. Agents start at stations along the long
//! sides of the pack.

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::model::{AgentKind, AgentSpec, CellSpec, ModeSpec, TaskSpec, ZoneSpec};

/// Size and make-up of a synthetic instance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticSpec {
    /// Number of tasks.
    pub tasks: usize,
    /// Number of precedence layers (≥ 1).
    pub layers: usize,
    /// Number of work zones (≥ 1).
    pub zones: usize,
    /// Operators.
    pub humans: usize,
    /// Robots.
    pub robots: usize,
    /// Probability that a robot can do a task.
    pub robot_share: f64,
    /// Seed.
    pub seed: u64,
}

impl SyntheticSpec {
    /// `tasks` tasks, layers ≈ √tasks, zones ≈ tasks/10 (at least 4), the given team.
    pub fn new(tasks: usize, humans: usize, robots: usize, seed: u64) -> Self {
        let tasks = tasks.max(1);
        SyntheticSpec {
            tasks,
            layers: ((tasks as f64).sqrt().round() as usize).max(1),
            zones: (tasks / 10).clamp(4, 64),
            humans,
            robots,
            robot_share: 0.6,
            seed,
        }
    }
}

/// Generates the task table and the cell.
pub fn synthetic(spec: &SyntheticSpec) -> (Vec<TaskSpec>, CellSpec) {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let n = spec.tasks.max(1);
    let layers = spec.layers.clamp(1, n);
    let nz = spec.zones.max(1);
    // Zones on a grid, the pack grown with the zone count.
    let cols = (nz as f64 * 1.6).sqrt().ceil() as usize;
    let rows = nz.div_ceil(cols);
    let scale = (nz as f64 / 10.0).sqrt().max(1.0);
    let (length, width) = (1.6 * scale, 1.0 * scale);
    let mut zones: Vec<ZoneSpec> = (0..nz)
        .map(|z| ZoneSpec {
            id: format!("z{z}"),
            x_m: Some((z % cols) as f64 / cols.max(1) as f64 * length + 0.5 * length / cols as f64),
            y_m: Some((z / cols) as f64 / rows.max(1) as f64 * width + 0.5 * width / rows as f64),
            z_m: Some(0.1),
        })
        .collect();
    // Layer of each task: as even as possible.
    let layer_of = |i: usize| i * layers / n;
    let layer_start: Vec<usize> = (0..=layers).map(|l| (0..n).find(|&i| layer_of(i) >= l).unwrap_or(n)).collect();
    let human_tools = ["nutrunner", "pry_tool", "hand", "wrench"];
    let robot_tools = ["nutrunner_ee", "gripper", "vacuum_gripper", "cutter_ee"];
    let mut tasks: Vec<TaskSpec> = Vec::with_capacity(n);
    let mut task_zone = vec![0usize; n];
    for i in 0..n {
        let l = layer_of(i);
        let mut predecessors = Vec::new();
        if l > 0 {
            let (a, b) = (layer_start[l - 1], layer_start[l]);
            for _ in 0..rng.random_range(1..=3) {
                let p = rng.random_range(a..b);
                if !predecessors.contains(&p) {
                    predecessors.push(p);
                }
            }
            if l > 1 && rng.random_bool(0.25) {
                let p = rng.random_range(layer_start[l - 2]..layer_start[l - 1]);
                if !predecessors.contains(&p) {
                    predecessors.push(p);
                }
            }
        }
        let zone = match predecessors.first() {
            Some(&p) if rng.random_bool(0.7) => {
                let near = task_zone[p] as i64 + rng.random_range(-1..=1);
                near.clamp(0, nz as i64 - 1) as usize
            }
            _ => rng.random_range(0..nz),
        };
        task_zone[i] = zone;
        let human_s = rng.random_range(10..=120) as f64;
        let robot_capable = rng.random_bool(spec.robot_share.clamp(0.0, 1.0));
        let robot_only = robot_capable && rng.random_bool(0.05);
        let tool_k = rng.random_range(0..4);
        let human = (!robot_only).then(|| ModeSpec { duration_s: human_s, tool: human_tools[tool_k].into() });
        let robot = robot_capable.then(|| ModeSpec {
            duration_s: (human_s * rng.random_range(1.2..2.0)).round(),
            tool: robot_tools[tool_k].into(),
        });
        tasks.push(TaskSpec {
            id: format!("T{i}"),
            description: format!("synthetic task {i}, layer {l}"),
            zone: format!("z{zone}"),
            predecessors: predecessors.iter().map(|p| format!("T{p}")).collect(),
            human,
            robot,
            na: None,
            taa: None,
        });
    }
    // Stations: humans along the front long side, robots along the back.
    let mut agents = Vec::new();
    for (kind, count, y, speed, change) in
        [(AgentKind::Human, spec.humans, -0.6, 1.0, 5.0), (AgentKind::Robot, spec.robots, width + 0.6, 0.5, 15.0)]
    {
        for k in 0..count {
            let station = format!("{}_station_{k}", kind.name());
            zones.push(ZoneSpec {
                id: station.clone(),
                x_m: Some((k as f64 + 0.5) / count as f64 * length),
                y_m: Some(y),
                z_m: Some(0.0),
            });
            agents.push(AgentSpec {
                id: format!("{}{k}", kind.name()),
                kind,
                start_zone: station,
                speed_m_per_s: speed,
                tool_change_s: change,
            });
        }
    }
    // A task no agent of the team can do gets the other kind's mode.
    for t in &mut tasks {
        if spec.humans == 0 && t.robot.is_none() {
            t.robot =
                t.human.clone().map(|m| ModeSpec { duration_s: (m.duration_s * 1.5).round(), tool: "gripper".into() });
        }
        if spec.robots == 0 && t.human.is_none() {
            t.human = t.robot.clone().map(|m| ModeSpec { duration_s: m.duration_s, tool: "hand".into() });
        }
    }
    (tasks, CellSpec { zones, agents, travel_time_s: None })
}
