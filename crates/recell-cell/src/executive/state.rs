//! What changes as the robot agent runs: its phase, the tool held, the
//! controllers of the current task, the supervisors, the watchdogs' memory
//! and the events not yet taken.

use nalgebra::{Point2, Point3};
use recell_arm::{ArmController, SafetySupervisor, TaskCycle};
use recell_core::planar::PlanarTwist;
use recell_core::shapes::Sphere;
use recell_kin::{ChainData, MAX_DOF};
use recell_nav::{Pose2, Workbench};

use super::RobotPhase;
use super::config::AgentConfig;
use crate::error::SetupError;
use crate::types::{Event, Localisation};

/// The robot agent's state.
pub(super) struct AgentState {
    /// Current phase.
    pub(super) phase: RobotPhase,
    /// The tool held (index into the instance's tools).
    pub(super) tool: Option<usize>,
    /// Events since the last [`super::RobotAgent::take_events`].
    pub(super) events: Vec<Event>,
    /// The arm's controller and task cycle while the arm works.
    pub(super) arm: Option<(ArmController, TaskCycle)>,
    /// The base's controller while it drives.
    pub(super) nav: Option<Workbench>,
    /// The arm's SSM supervisor.
    pub(super) arm_sup: SafetySupervisor,
    /// The base's SSM supervisor.
    pub(super) base_sup: SafetySupervisor,
    /// The localisation of the current task.
    pub(super) localisation: Option<Localisation>,
    /// The arm chain's workspace.
    pub(super) data: ChainData,
    /// The arm's spheres placed for the base's separation while it drives.
    pub(super) drive_spheres: Vec<Sphere>,
    /// Whether `data` holds the FK of the arm's last known joints.
    pub(super) drive_arm_known: bool,
    /// The joints (their count and values) at which `data` and
    /// `drive_arm_known` were last worked out for the drive, while nothing
    /// else wrote `data` since: FK at bit for bit the same joints would
    /// repeat the same arithmetic.
    pub(super) drive_fk_q: Option<(usize, [f64; MAX_DOF])>,
    /// The last base pose seen, with its time, s.
    pub(super) last_pose: Option<(f64, Pose2)>,
    /// The last base command.
    pub(super) last_base_cmd: PlanarTwist,
    /// After a pose jump the base holds until then, s.
    pub(super) jump_hold_until_s: f64,
    /// The base's response window: start time (s), start pose, commanded
    /// travel (m) and turn (rad) so far.
    pub(super) watch: Option<(f64, Pose2, f64, f64)>,
    /// Whether the base is not following its commands.
    pub(super) unresponsive: bool,
    /// The time of the last operator skeleton used for the speed, s.
    pub(super) last_operator_time_s: f64,
    /// The operator's centre then.
    pub(super) last_operator_center: Option<Point2<f64>>,
    /// The operator's smoothed speed, m/s.
    pub(super) operator_speed_m_s: f64,
    /// Whether the base's supervisor is in a protective stop.
    pub(super) base_in_stop: bool,
    /// Whether the arm's supervisor is in a protective stop.
    pub(super) arm_in_stop: bool,
    /// Entries into a protective stop, arm and base.
    pub(super) stop_events: usize,
    /// Abandoned approaches (target out of reach), by task.
    pub(super) approach_failures: Vec<u32>,
    /// Since when the arm's controller has failed on every tick, s (None:
    /// it works).
    pub(super) arm_fault_since_s: Option<f64>,
}

impl AgentState {
    /// At the start: choosing the first task, no tool, nothing seen yet.
    pub(super) fn new(config: &AgentConfig) -> Result<Self, SetupError> {
        let supervisor =
            || SafetySupervisor::new(config.supervisor).map_err(|e| SetupError::field("safety.supervisor", e));
        Ok(Self {
            phase: RobotPhase::Select,
            tool: None,
            events: Vec::new(),
            arm: None,
            nav: None,
            arm_sup: supervisor()?,
            base_sup: supervisor()?,
            localisation: None,
            data: ChainData::new(&config.chain),
            drive_spheres: vec![Sphere::new(Point3::origin(), 0.0); config.spheres.spheres().len()],
            drive_arm_known: false,
            drive_fk_q: None,
            last_pose: None,
            last_base_cmd: PlanarTwist::default(),
            jump_hold_until_s: f64::NEG_INFINITY,
            watch: None,
            unresponsive: false,
            last_operator_time_s: f64::NEG_INFINITY,
            last_operator_center: None,
            operator_speed_m_s: 0.0,
            base_in_stop: false,
            arm_in_stop: false,
            stop_events: 0,
            approach_failures: vec![0; config.task_ids.len()],
            arm_fault_since_s: None,
        })
    }
}
