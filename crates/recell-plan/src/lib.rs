//! Disassembly planning for a human–robot cell (dissertation, chapter 2).
//!
//! Who does which disassembly step, in which order, and when: the 2017
//! Chevrolet Bolt task data ([`bundled`]), its file formats ([`io`]), the
//! dissertation's randomised list scheduling ([`random`]), an optimiser
//! ([`optimize`]) with a lower bound ([`bound`]), an independent validator
//! ([`validate`]), the resolved instance as JSON for other solvers
//! ([`export`]) and synthetic instances for scale ([`generate`]).
//!
//! # The scheduling model
//!
//! * **Agents** (default one human, one robot; any number of each): a kind
//!   (human or robot), a start zone, a speed `v` (m/s) and a tool-change time
//!   `c` (s). At time 0 an agent is in its start zone and holds no tool.
//! * **Tasks**: a zone, a set of predecessors, and for each kind either a
//!   duration `d` (s) and a tool, or nothing (that kind cannot do it).
//! * An agent does one task at a time, without pre-emption, in a sequence.
//!   Before each task of its sequence it travels from the previous task's
//!   zone (the start zone for the first task) to the task's zone, taking the
//!   Euclidean distance between the zones divided by `v`, or the entry of the
//!   cell's explicit travel-time matrix; and it changes tool, taking `c`, if
//!   the task's tool differs from the one it holds (always before its first
//!   task). So `start(j) ≥ end(i) + travel(zone i → zone j) + c·[tool i ≠ tool j]`
//!   for consecutive tasks `i, j` of one agent.
//! * A task starts only after all its predecessors have ended.
//! * **Zone exclusion**: a human's task and a robot's task in the same zone
//!   never overlap in time; whichever comes second waits, stopped. (This is
//!   the dissertation's shared-workspace stop; two agents of the same kind may
//!   share a zone. Travel is not constrained.)
//! * **Objective**: the makespan (cycle time), the latest task end over all agents.
//!
//! Reported per scheduled task: `start_s`, `end_s`, and the gap before it split
//! into `travel_s`, `tool_change_s`, `wait_s` (waiting for predecessors) and
//! `blocked_s` (stopped by zone exclusion), in that order. Per agent:
//! `busy_s`, `travel_s`, `tool_change_s`, `blocked_s`, and `idle_s` = makespan
//! minus those four (waiting for predecessors and time after the last task).
//!
//! # Use
//!
//! ```
//! use recell_plan::{bundled, optimize, random, validate};
//! let inst = bundled::bolt();
//! let rnd = random::random_search(&inst, 200, 7, &|_| {});
//! validate::validate(&inst, &rnd.best).unwrap();
//! let opts = optimize::OptimizeOptions { iterations: 5_000, initial_runs: 100, chains: 1, ..Default::default() };
//! let opt = optimize::optimize(&inst, &opts);
//! validate::validate(&inst, &opt.best).unwrap();
//! assert!(opt.best.makespan_s >= opt.lower_bound.value_s);
//! for (a, seq) in opt.best.agents.iter().enumerate() {
//!     let ids: Vec<&str> = seq.tasks.iter().map(|t| inst.tasks[t.task].id.as_str()).collect();
//!     println!("{}: {}", inst.agents[a].id, ids.join(" "));
//! }
//! ```
#![warn(missing_docs)]

pub mod bound;
pub mod bundled;
pub mod error;
pub mod export;
pub mod generate;
pub mod io;
pub mod model;
pub mod optimize;
pub mod random;
pub mod schedule;
pub mod sgs;
pub mod validate;

pub use bound::{LowerBound, lower_bound};
pub use error::PlanError;
pub use model::{
    Agent, AgentKind, AgentSpec, CellSpec, Instance, Mode, ModeSpec, Origins, Task, TaskSpec, TravelSpec, Zone,
    ZoneSpec,
};
pub use optimize::{OptimizeOptions, OptimizeResult, optimize};
pub use random::{RandomResult, random_search};
pub use schedule::{AgentSchedule, AgentTotals, Schedule, ScheduleReport, ScheduledTask};
pub use validate::{Violation, validate};
