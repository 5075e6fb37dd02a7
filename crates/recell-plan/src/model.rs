//! The scheduling model: file-level specifications ([`TaskSpec`], [`CellSpec`])
//! and the resolved, validated [`Instance`] that the solvers work on.
//!
//! Resolving turns ids into indices, computes every agent's travel-time
//! matrix between zones (Euclidean distance / speed unless the cell file gives
//! a matrix), and checks the whole: ids unique and known, numbers finite and
//! non-negative, no precedence cycle, every task doable by some agent.

use std::collections::HashMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::PlanError;

/// The two kinds of agent. Zone exclusion holds between a human and a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AgentKind {
    /// An operator.
    Human,
    /// A mobile manipulator.
    Robot,
}

impl AgentKind {
    /// Both kinds, in index order.
    pub const ALL: [AgentKind; 2] = [AgentKind::Human, AgentKind::Robot];

    /// 0 for human, 1 for robot (index into [`Task::modes`]).
    pub fn index(self) -> usize {
        match self {
            AgentKind::Human => 0,
            AgentKind::Robot => 1,
        }
    }

    /// "human" or "robot".
    pub fn name(self) -> &'static str {
        match self {
            AgentKind::Human => "human",
            AgentKind::Robot => "robot",
        }
    }
}

impl fmt::Display for AgentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How one kind of agent does a task, as given in a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeSpec {
    /// Processing time, s.
    pub duration_s: f64,
    /// Tool the agent must hold.
    pub tool: String,
}

/// One task as given in a task table (CSV, XLSX or TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Unique id, e.g. "D17".
    pub id: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Zone id where the task happens.
    pub zone: String,
    /// Ids of the tasks that must finish before this one starts.
    #[serde(default)]
    pub predecessors: Vec<String>,
    /// Duration and tool for a human; `None` = humans cannot do it.
    #[serde(default)]
    pub human: Option<ModeSpec>,
    /// Duration and tool for a robot; `None` = robots cannot do it.
    #[serde(default)]
    pub robot: Option<ModeSpec>,
    /// Necessity to automate (Table 2.2), if known.
    #[serde(default)]
    pub na: Option<f64>,
    /// Technical ability to automate (Table 2.2), if known.
    #[serde(default)]
    pub taa: Option<f64>,
}

/// A zone of the cell, as given in the cell file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneSpec {
    /// Unique id.
    pub id: String,
    /// Position, m (pack frame). Needed unless a travel matrix covers the zone.
    #[serde(default)]
    pub x_m: Option<f64>,
    /// Position, m.
    #[serde(default)]
    pub y_m: Option<f64>,
    /// Height, m (0 when omitted).
    #[serde(default)]
    pub z_m: Option<f64>,
}

/// An agent as given in the cell file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// Unique id.
    pub id: String,
    /// Human or robot.
    pub kind: AgentKind,
    /// Zone where the agent is at time 0.
    pub start_zone: String,
    /// Walking or driving speed, m/s (> 0).
    pub speed_m_per_s: f64,
    /// Time to change from one tool to another (or to pick up the first), s.
    pub tool_change_s: f64,
}

/// An explicit travel-time matrix (the same for every agent), replacing
/// distance / speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TravelSpec {
    /// Zone ids naming the rows and columns.
    pub zones: Vec<String>,
    /// `time_s[i][j]`: travel from `zones[i]` to `zones[j]`, s.
    pub time_s: Vec<Vec<f64>>,
}

/// The cell: zones with coordinates and the agents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSpec {
    /// The zones.
    #[serde(rename = "zone", default)]
    pub zones: Vec<ZoneSpec>,
    /// The agents.
    #[serde(rename = "agent", default)]
    pub agents: Vec<AgentSpec>,
    /// Optional travel-time matrix.
    #[serde(default)]
    pub travel_time_s: Option<TravelSpec>,
}

/// How one kind of agent does a task (resolved).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Processing time, s.
    pub duration_s: f64,
    /// Index into [`Instance::tools`].
    pub tool: usize,
}

/// A resolved task.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Id from the file.
    pub id: String,
    /// Free text.
    pub description: String,
    /// Index into [`Instance::zones`].
    pub zone: usize,
    /// Indices of the predecessor tasks.
    pub predecessors: Vec<usize>,
    /// `modes[kind.index()]`: how that kind does it, `None` if it cannot.
    pub modes: [Option<Mode>; 2],
    /// Necessity to automate, if given.
    pub na: Option<f64>,
    /// Technical ability to automate, if given.
    pub taa: Option<f64>,
}

impl Task {
    /// The mode for an agent kind.
    pub fn mode(&self, kind: AgentKind) -> Option<Mode> {
        self.modes[kind.index()]
    }
}

/// A resolved zone.
#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    /// Id from the file.
    pub id: String,
    /// Position in metres, if given.
    pub position_m: Option<[f64; 3]>,
}

/// A resolved agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    /// Id from the file.
    pub id: String,
    /// Human or robot.
    pub kind: AgentKind,
    /// Index of the start zone.
    pub start_zone: usize,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Tool-change time, s.
    pub tool_change_s: f64,
}

/// A validated planning problem. Immutable; every solver takes `&Instance`.
#[derive(Debug, Clone)]
pub struct Instance {
    /// Tasks; a task's index is its [`TaskId`](usize) everywhere.
    pub tasks: Vec<Task>,
    /// Zones.
    pub zones: Vec<Zone>,
    /// Agents.
    pub agents: Vec<Agent>,
    /// Tool names; `Mode::tool` indexes this.
    pub tools: Vec<String>,
    /// agents × zones × zones travel times, s.
    travel_s: Vec<f64>,
    successors: Vec<Vec<usize>>,
    topological_order: Vec<usize>,
}

/// Ids to indices; on an empty or repeated id, the error and the index of the item.
fn index_ids<'a>(
    what: &'static str,
    ids: impl Iterator<Item = &'a str>,
) -> Result<HashMap<&'a str, usize>, (PlanError, usize)> {
    let mut map = HashMap::new();
    for (i, id) in ids.enumerate() {
        if id.trim().is_empty() {
            return Err((PlanError::Invalid(format!("{what} number {} has an empty id", i + 1)), i));
        }
        if map.insert(id, i).is_some() {
            return Err((PlanError::DuplicateId { what, id: id.to_string() }, i));
        }
    }
    Ok(map)
}

/// Where the items of an instance were read, so that an error names the
/// file and the row (or line) and field: one row per task, zone and agent,
/// in file order. Missing rows are left out of messages.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Origins {
    /// The task table's file.
    pub tasks_file: String,
    /// Row (CSV, spreadsheet) or line (TOML) of each task.
    pub task_rows: Vec<usize>,
    /// The cell file.
    pub cell_file: String,
    /// Line of each `[[zone]]`.
    pub zone_rows: Vec<usize>,
    /// Line of each `[[agent]]`.
    pub agent_rows: Vec<usize>,
}

/// Which item an error is about.
#[derive(Debug, Clone, Copy)]
enum Item {
    Task(usize),
    Zone(usize),
    Agent(usize),
    Cell,
    Tasks,
}

/// The most zones, agents and tasks an instance may have: the travel table
/// holds agents × zones² times, bounded by [`MAX_TRAVEL_ENTRIES`].
pub const MAX_ITEMS: usize = 100_000;
/// The most entries of the travel-time table (agents × zones²): 200 MB.
pub const MAX_TRAVEL_ENTRIES: usize = 25_000_000;

impl Instance {
    /// Resolves and validates tasks and a cell into an instance.
    pub fn new(task_specs: &[TaskSpec], cell: &CellSpec) -> Result<Instance, PlanError> {
        Self::build(task_specs, cell).map_err(|(e, _, _)| e)
    }

    /// [`Instance::new`], with errors that name the file, row and field the
    /// problem is in.
    pub fn new_located(task_specs: &[TaskSpec], cell: &CellSpec, origins: &Origins) -> Result<Instance, PlanError> {
        Self::build(task_specs, cell).map_err(|(e, item, field)| {
            let (file, row) = match item {
                Item::Task(i) => (&origins.tasks_file, origins.task_rows.get(i).copied()),
                Item::Zone(i) => (&origins.cell_file, origins.zone_rows.get(i).copied()),
                Item::Agent(i) => (&origins.cell_file, origins.agent_rows.get(i).copied()),
                Item::Cell => (&origins.cell_file, None),
                Item::Tasks => (&origins.tasks_file, None),
            };
            if file.is_empty() {
                return e;
            }
            PlanError::At { file: file.clone(), row, field: field.map(str::to_string), source: Box::new(e) }
        })
    }

    fn build(task_specs: &[TaskSpec], cell: &CellSpec) -> Result<Instance, (PlanError, Item, Option<&'static str>)> {
        use recell_core::limits::{self, Range};
        let number = |what: String, r: Range, v: f64| {
            r.check(&what, v).map_err(|e| PlanError::BadNumber { what, value: v, expected: e.range })
        };
        if task_specs.is_empty() {
            return Err((PlanError::Invalid("the task table has no tasks".into()), Item::Tasks, None));
        }
        if cell.agents.is_empty() {
            return Err((PlanError::Invalid("the cell has no agents".into()), Item::Cell, None));
        }
        for (what, n, item) in [
            ("tasks", task_specs.len(), Item::Tasks),
            ("zones", cell.zones.len(), Item::Cell),
            ("agents", cell.agents.len(), Item::Cell),
        ] {
            if n > MAX_ITEMS {
                return Err((PlanError::Invalid(format!("{n} {what}: at most {MAX_ITEMS}")), item, None));
            }
        }
        let entries = cell.agents.len().saturating_mul(cell.zones.len()).saturating_mul(cell.zones.len());
        if entries > MAX_TRAVEL_ENTRIES {
            return Err((
                PlanError::Invalid(format!(
                    "{} agents × {} zones² = {entries} travel times: at most {MAX_TRAVEL_ENTRIES}",
                    cell.agents.len(),
                    cell.zones.len()
                )),
                Item::Cell,
                None,
            ));
        }
        let task_index = index_ids("task", task_specs.iter().map(|t| t.id.as_str()))
            .map_err(|(e, i)| (e, Item::Task(i), Some("id")))?;
        let zone_index = index_ids("zone", cell.zones.iter().map(|z| z.id.as_str()))
            .map_err(|(e, i)| (e, Item::Zone(i), Some("id")))?;
        index_ids("agent", cell.agents.iter().map(|a| a.id.as_str()))
            .map_err(|(e, i)| (e, Item::Agent(i), Some("id")))?;

        // Zones and their coordinates.
        let mut zones = Vec::with_capacity(cell.zones.len());
        for (k, z) in cell.zones.iter().enumerate() {
            let position_m = match (z.x_m, z.y_m) {
                (Some(x), Some(y)) => {
                    let zz = z.z_m.unwrap_or(0.0);
                    for (name, v) in [("x_m", x), ("y_m", y), ("z_m", zz)] {
                        number(format!("zone {} {name}", z.id), limits::POSITION_M, v)
                            .map_err(|e| (e, Item::Zone(k), Some(name)))?;
                    }
                    Some([x, y, zz])
                }
                _ => None,
            };
            zones.push(Zone { id: z.id.clone(), position_m });
        }

        // Agents.
        let mut agents = Vec::with_capacity(cell.agents.len());
        for (k, a) in cell.agents.iter().enumerate() {
            let start_zone = *zone_index.get(a.start_zone.as_str()).ok_or_else(|| {
                let e = PlanError::UnknownId {
                    what: "start zone",
                    id: a.start_zone.clone(),
                    referrer: format!("agent {}", a.id),
                };
                (e, Item::Agent(k), Some("start_zone"))
            })?;
            number(format!("agent {} speed_m_per_s", a.id), limits::SPEED_M_S, a.speed_m_per_s)
                .map_err(|e| (e, Item::Agent(k), Some("speed_m_per_s")))?;
            number(format!("agent {} tool_change_s", a.id), limits::DURATION_OR_ZERO_S, a.tool_change_s)
                .map_err(|e| (e, Item::Agent(k), Some("tool_change_s")))?;
            agents.push(Agent {
                id: a.id.clone(),
                kind: a.kind,
                start_zone,
                speed_m_per_s: a.speed_m_per_s,
                tool_change_s: a.tool_change_s,
            });
        }
        let kinds_present: Vec<AgentKind> =
            AgentKind::ALL.into_iter().filter(|k| agents.iter().any(|a| a.kind == *k)).collect();

        // Tasks.
        let mut tools: Vec<String> = Vec::new();
        let mut tasks = Vec::with_capacity(task_specs.len());
        for (k, t) in task_specs.iter().enumerate() {
            let at = |field: &'static str| move |e: PlanError| (e, Item::Task(k), Some(field));
            let zone = *zone_index
                .get(t.zone.as_str())
                .ok_or_else(|| PlanError::UnknownId {
                    what: "zone",
                    id: t.zone.clone(),
                    referrer: format!("task {}", t.id),
                })
                .map_err(at("zone"))?;
            let mut predecessors = Vec::with_capacity(t.predecessors.len());
            for p in &t.predecessors {
                let pi = *task_index
                    .get(p.as_str())
                    .ok_or_else(|| PlanError::UnknownId {
                        what: "predecessor",
                        id: p.clone(),
                        referrer: format!("task {}", t.id),
                    })
                    .map_err(at("predecessors"))?;
                if !predecessors.contains(&pi) {
                    predecessors.push(pi);
                }
            }
            for (name, v) in [("na", t.na), ("taa", t.taa)] {
                if let Some(v) = v {
                    // Five criteria scored −2…+2 with weight 10 (section 2.3, Table 2.1).
                    number(format!("task {} {name}", t.id), Range::closed(-100.0, 100.0, ""), v)
                        .map_err(at(if name == "na" { "na" } else { "taa" }))?;
                }
            }
            let mut modes = [None, None];
            for (kind, spec) in [(AgentKind::Human, &t.human), (AgentKind::Robot, &t.robot)] {
                if let Some(m) = spec {
                    let field = if kind == AgentKind::Human { "human_s" } else { "robot_s" };
                    number(format!("task {} {}_s", t.id, kind), limits::DURATION_OR_ZERO_S, m.duration_s)
                        .map_err(at(field))?;
                    if m.tool.trim().is_empty() {
                        let tool_field = if kind == AgentKind::Human { "human_tool" } else { "robot_tool" };
                        return Err(at(tool_field)(PlanError::Invalid(format!(
                            "task {}: {} mode has an empty tool name",
                            t.id, kind
                        ))));
                    }
                    let tool = match tools.iter().position(|x| *x == m.tool) {
                        Some(i) => i,
                        None => {
                            tools.push(m.tool.clone());
                            tools.len() - 1
                        }
                    };
                    modes[kind.index()] = Some(Mode { duration_s: m.duration_s, tool });
                }
            }
            if !kinds_present.iter().any(|k| modes[k.index()].is_some()) {
                let names = |ks: &mut dyn Iterator<Item = AgentKind>| {
                    let v: Vec<&str> = ks.map(|k| k.name()).collect();
                    if v.is_empty() { "none".to_string() } else { v.join(", ") }
                };
                return Err(at("id")(PlanError::NoCapableAgent {
                    task: t.id.clone(),
                    kinds: names(&mut AgentKind::ALL.into_iter().filter(|k| modes[k.index()].is_some())),
                    agents: names(&mut kinds_present.iter().copied()),
                }));
            }
            tasks.push(Task {
                id: t.id.clone(),
                description: t.description.clone(),
                zone,
                predecessors,
                modes,
                na: t.na,
                taa: t.taa,
            });
        }

        let mut successors = vec![Vec::new(); tasks.len()];
        for (i, t) in tasks.iter().enumerate() {
            for &p in &t.predecessors {
                successors[p].push(i);
            }
        }
        let topological_order =
            topological_order(&tasks, &successors).map_err(|(e, i)| (e, Item::Task(i), Some("predecessors")))?;
        let travel_s = travel_matrices(&zones, &agents, &zone_index, cell.travel_time_s.as_ref(), &tasks).map_err(
            |(e, zone)| (e, zone.map_or(Item::Cell, Item::Zone), zone.map_or(Some("travel_time_s"), |_| None)),
        )?;
        Ok(Instance { tasks, zones, agents, tools, travel_s, successors, topological_order })
    }

    /// Travel time of `agent` from zone `from` to zone `to`, s.
    #[inline]
    pub fn travel_s(&self, agent: usize, from: usize, to: usize) -> f64 {
        let n = self.zones.len();
        self.travel_s[(agent * n + from) * n + to]
    }

    /// Tasks that list `task` as a predecessor.
    pub fn successors(&self, task: usize) -> &[usize] {
        &self.successors[task]
    }

    /// A fixed topological order of the tasks (predecessors first).
    pub fn topological_order(&self) -> &[usize] {
        &self.topological_order
    }

    /// The mode of `task` for `agent`, `None` if the agent cannot do it.
    #[inline]
    pub fn mode(&self, task: usize, agent: usize) -> Option<Mode> {
        self.tasks[task].modes[self.agents[agent].kind.index()]
    }

    /// Number of agents of a kind.
    pub fn agents_of_kind(&self, kind: AgentKind) -> usize {
        self.agents.iter().filter(|a| a.kind == kind).count()
    }

    /// Index of the task with this id.
    pub fn task_index(&self, id: &str) -> Option<usize> {
        self.tasks.iter().position(|t| t.id == id)
    }

    /// Index of the agent with this id.
    pub fn agent_index(&self, id: &str) -> Option<usize> {
        self.agents.iter().position(|a| a.id == id)
    }
}

/// Kahn's algorithm; on a cycle, walks predecessors among the unsorted tasks
/// until one repeats and returns that cycle in precedence order.
/// On a cycle, the error and the index of a task on it.
fn topological_order(tasks: &[Task], successors: &[Vec<usize>]) -> Result<Vec<usize>, (PlanError, usize)> {
    let n = tasks.len();
    let mut indegree: Vec<usize> = tasks.iter().map(|t| t.predecessors.len()).collect();
    let mut ready: Vec<usize> = (0..n).rev().filter(|&i| indegree[i] == 0).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(i) = ready.pop() {
        order.push(i);
        for &s in successors[i].iter().rev() {
            indegree[s] -= 1;
            if indegree[s] == 0 {
                ready.push(s);
            }
        }
    }
    if order.len() == n {
        return Ok(order);
    }
    // Every unsorted task has an unsorted predecessor: follow them.
    let start = (0..n).find(|&i| indegree[i] > 0).expect("some task is unsorted");
    let mut seen_at = vec![usize::MAX; n];
    let mut path = Vec::new();
    let mut cur = start;
    while seen_at[cur] == usize::MAX {
        seen_at[cur] = path.len();
        path.push(cur);
        cur = *tasks[cur]
            .predecessors
            .iter()
            .find(|&&p| indegree[p] > 0)
            .expect("unsorted task has an unsorted predecessor");
    }
    let id = |i: usize| tasks[i].id.clone();
    let mut cycle = vec![id(cur)];
    cycle.extend(path[seen_at[cur] + 1..].iter().rev().map(|&i| id(i)));
    cycle.push(id(cur));
    Err((PlanError::Cycle { cycle }, cur))
}

fn travel_matrices(
    zones: &[Zone],
    agents: &[Agent],
    zone_index: &HashMap<&str, usize>,
    explicit: Option<&TravelSpec>,
    tasks: &[Task],
) -> Result<Vec<f64>, (PlanError, Option<usize>)> {
    let n = zones.len();
    // Explicit matrix: rows/columns by zone id.
    let mut given = vec![None; n * n];
    if let Some(m) = explicit {
        let mut idx = Vec::with_capacity(m.zones.len());
        for z in &m.zones {
            idx.push(*zone_index.get(z.as_str()).ok_or_else(|| {
                (PlanError::UnknownId { what: "zone", id: z.clone(), referrer: "travel_time_s.zones".into() }, None)
            })?);
        }
        if m.time_s.len() != idx.len() {
            return Err((
                PlanError::Invalid(format!("travel_time_s.time_s has {} rows for {} zones", m.time_s.len(), idx.len())),
                None,
            ));
        }
        for (r, row) in m.time_s.iter().enumerate() {
            if row.len() != idx.len() {
                return Err((
                    PlanError::Invalid(format!(
                        "travel_time_s.time_s row {} has {} entries for {} zones",
                        r + 1,
                        row.len(),
                        idx.len()
                    )),
                    None,
                ));
            }
            for (c, &v) in row.iter().enumerate() {
                let what = format!("travel_time_s.time_s[{}][{}]", r + 1, c + 1);
                recell_core::limits::DURATION_OR_ZERO_S
                    .check(&what, v)
                    .map_err(|e| (PlanError::BadNumber { what, value: v, expected: e.range }, None))?;
                given[idx[r] * n + idx[c]] = Some(v);
            }
        }
    }
    // Zones that take part in travel: task zones and start zones.
    let mut used = vec![false; n];
    tasks.iter().for_each(|t| used[t.zone] = true);
    agents.iter().for_each(|a| used[a.start_zone] = true);
    for (i, z) in zones.iter().enumerate() {
        let covered =
            (0..n).filter(|&j| used[j] && j != i).all(|j| given[i * n + j].is_some() && given[j * n + i].is_some());
        if used[i] && z.position_m.is_none() && !covered {
            return Err((PlanError::NoCoordinates { zone: z.id.clone() }, Some(i)));
        }
    }
    let mut out = vec![0.0; agents.len() * n * n];
    for (a, agent) in agents.iter().enumerate() {
        for i in 0..n {
            for j in 0..n {
                let t = if i == j {
                    given[i * n + j].unwrap_or(0.0)
                } else if let Some(v) = given[i * n + j] {
                    v
                } else if let (Some(p), Some(q)) = (zones[i].position_m, zones[j].position_m) {
                    let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                    d / agent.speed_m_per_s
                } else {
                    0.0 // never used: one of the zones takes no part in travel
                };
                out[(a * n + i) * n + j] = t;
            }
        }
    }
    Ok(out)
}
