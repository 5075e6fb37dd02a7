//! What the robot agent is configured with: copied out of the cell when the
//! agent is built, never changed after.

use nalgebra::{Isometry3, Point2, Point3, Vector2};
use recell_arm::{ControllerParams, SphereModel, SupervisorParams};
use recell_kin::Chain;
use recell_nav::analysis::gamma_for_gradient_fraction;
use recell_nav::field::TableField;
use recell_nav::{Pose2, TrackerParams};
use recell_plan::AgentKind;

use super::arm::arm_model;
use crate::cell::{ArmTaskSection, Cell, GazeSection};
use crate::error::SetupError;

/// The robot agent's configuration: the tasks and zones as the robot sees
/// them, its arm, and the cell's numbers it needs.
#[derive(Debug, Clone)]
pub(super) struct AgentConfig {
    /// Each task's id (instance order), for the events.
    pub(super) task_ids: Vec<String>,
    /// Each task's zone.
    pub(super) task_zone: Vec<usize>,
    /// Each task's robot tool (None: not a robot task).
    pub(super) task_tool: Vec<Option<usize>>,
    /// Each task's robot duration, s (0 when not a robot task).
    pub(super) task_duration_s: Vec<f64>,
    /// Each zone's position in the pack frame (the planner's), m.
    pub(super) zone_positions: Vec<Point2<f64>>,
    /// The robot's tool change, s.
    pub(super) tool_change_s: f64,
    /// The arm chain with the cell's locked joint held.
    pub(super) chain: Chain,
    /// The arm's collision spheres.
    pub(super) spheres: SphereModel,
    /// Each zone's base station (world).
    pub(super) stations: Vec<Option<Pose2>>,
    /// Each zone's arm target (pack frame).
    pub(super) targets_in_pack: Vec<Option<Point3<f64>>>,
    /// The arm base on the mobile base.
    pub(super) base_from_arm: Isometry3<f64>,
    /// The base's gradient tracker.
    pub(super) tracker: TrackerParams,
    /// The table's field.
    pub(super) table: TableField,
    /// The station attractor's σ.
    pub(super) goal_sigma: f64,
    /// The operator repulsor's β.
    pub(super) operator_beta: f64,
    /// The operator repulsor's γ (from its field radius).
    pub(super) operator_gamma: f64,
    /// The base footprint's radius, m.
    pub(super) base_radius_m: f64,
    /// The arm's task cycle.
    pub(super) task: ArmTaskSection,
    /// The arm's control law.
    pub(super) control: ControllerParams,
    /// Whether the task clock slows while the arm is repelled.
    pub(super) pause_task_when_repelled: bool,
    /// A pose reading this far from where the base can be is a jump, m.
    pub(super) pose_jump_m: f64,
    /// The wait after a pose jump, s.
    pub(super) pose_jump_hold_s: f64,
    /// The base's top speed, m/s.
    pub(super) v_max_m_s: f64,
    /// The gaze cue (None: no cue, or not enabled).
    pub(super) gaze: Option<GazeSection>,
    /// The SSM supervisors' parameters (arm and base).
    pub(super) supervisor: SupervisorParams,
}

impl AgentConfig {
    /// Out of the cell, with the gaze cue `gaze`; checks that `q_home` fits
    /// the arm.
    pub(super) fn new(cell: &Cell, q_home: &[f64], gaze: Option<GazeSection>) -> Result<Self, SetupError> {
        let f = &cell.file;
        let (chain, spheres) = arm_model(cell)?;
        chain.check_q(q_home, true).map_err(|e| SetupError::field("robot.home", e))?;
        let base = recell_sim::base::BaseModel::by_name(&f.robot.base)
            .ok_or_else(|| SetupError::field("robot.base", format!("unknown base '{}'", f.robot.base)))?;
        let w = &f.workbench;
        let n = &f.robot.nav;
        let inst = &cell.instance;
        let robot_agent =
            inst.agents.iter().find(|a| a.kind == AgentKind::Robot).ok_or(SetupError::NoAgent("robot"))?;
        let mut supervisor = f.safety.supervisor;
        supervisor.log_capacity = supervisor.log_capacity.min(1024);
        Ok(Self {
            task_ids: inst.tasks.iter().map(|t| t.id.clone()).collect(),
            task_zone: inst.tasks.iter().map(|t| t.zone).collect(),
            task_tool: inst.tasks.iter().map(|t| t.mode(AgentKind::Robot).map(|m| m.tool)).collect(),
            task_duration_s: inst
                .tasks
                .iter()
                .map(|t| t.mode(AgentKind::Robot).map_or(0.0, |m| m.duration_s))
                .collect(),
            zone_positions: inst
                .zones
                .iter()
                .map(|z| z.position_m.map_or(Point2::origin(), |p| Point2::new(p[0], p[1])))
                .collect(),
            tool_change_s: robot_agent.tool_change_s,
            chain,
            spheres,
            stations: cell.zones.iter().map(|z| z.robot_station).collect(),
            targets_in_pack: cell.zones.iter().map(|z| z.robot_target_in_pack).collect(),
            base_from_arm: cell.base_from_arm(),
            tracker: TrackerParams {
                gain: n.gain,
                accel_m_s2: n.accel_m_s2,
                v_max_m_s: n.v_max_m_s,
                omega_max_rad_s: n.omega_max_rad_s,
                goal_tolerance_m: n.goal_tolerance_m,
            },
            table: TableField {
                center: Point2::new(w.center_m[0], w.center_m[1]),
                heading_rad: 0.0,
                half_size: Vector2::new(w.field_size_m[0] / 2.0, w.field_size_m[1] / 2.0),
                k: w.field_k,
                gamma: w.field_gamma,
            },
            goal_sigma: n.goal_sigma,
            operator_beta: n.operator_beta,
            operator_gamma: gamma_for_gradient_fraction(n.operator_field_radius_m, 0.3).unwrap_or(1.0),
            base_radius_m: base.radius_m,
            task: f.robot.task,
            control: f.robot.control,
            pause_task_when_repelled: f.safety.pause_task_when_repelled,
            pose_jump_m: n.pose_jump_m,
            pose_jump_hold_s: n.pose_jump_hold_s,
            v_max_m_s: n.v_max_m_s,
            gaze: gaze.filter(|g| g.enabled),
            supervisor,
        })
    }
}
