//! The executive: runs the plan. [`Dispatcher`] keeps the tasks' states and
//! decides when an agent may start its next task (the planner's semantics:
//! each agent in its planned order, a task starts when its predecessors are
//! done and no agent of the other kind works in its zone). [`RobotAgent`] is
//! the robot's side: for each task it drives the base to the zone's station
//! (table field and the operator as a moving repulsor, section 5.3.1 and
//! 5.4.1), changes tools, localises from the marker camera (section 5.1.4),
//! waits for the zone, and does the arm's task cycle (approach, work,
//! retract) with the repulsive control law and the SSM supervisor. The same
//! agent runs in the simulator and over ROS 2: it only sees a [`Perception`]
//! and returns a [`RobotCommand`].

mod agent;
mod arm;
mod base;
mod config;
mod dispatcher;
mod human;
mod phase;
mod robot_io;
mod state;

pub use agent::RobotAgent;
pub use arm::arm_model;
pub use base::base_operator_distance;
pub use dispatcher::{Dispatcher, TaskState};
pub use human::{HumanByPlan, HumanByReports, report_id};
pub use phase::RobotPhase;
pub use robot_io::{Perception, RobotCommand};
