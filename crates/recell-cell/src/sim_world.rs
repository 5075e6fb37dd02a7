//! The simulated cell's world: the base and the arm as the robot's drivers
//! would move them, the SLAM pose and the Kinect skeleton streams through
//! their sensor models, the synthetic marker camera, the simulated operator
//! who follows the operator display and reports starts and ends, and the
//! faults of [`Faults`]. The world knows the truth; the runtime sees only
//! what [`SimWorld::input`] hands it. Both the in-process driver
//! ([`crate::run::simulate`]) and the DDS world of `recell-ros` step this
//! one world.

use nalgebra::{Isometry3, Point2, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recell_arm::SphereModel;
use recell_core::shapes::Sphere;
use recell_core::skeleton::{
    FusedSkeleton, JOINT_COUNT, OperatorCapsules, SkeletonFrame, TrackingState, body_capsules,
};
use recell_kin::{Chain, ChainData, forward_kinematics};
use recell_nav::{PlanarTwist, Pose2};
use recell_plan::AgentKind;
use recell_sim::Sensor;
use recell_sim::arm::operator::ReachPose;
use recell_sim::base::{Base, BaseModel};
use recell_sim::camera::{SyntheticCamera, occluding_balls};
use recell_vision::GrayImage;
use recell_vision::render::RayCache;

use crate::cell::{Cell, GazeSection, world_from_base};
use crate::error::{RunError, SetupError};
use crate::executive::arm_model;
use crate::operator::SimOperator;
use crate::replan::PlanReply;
use crate::run::{SimOptions, inside};
use crate::runtime::{CameraImage, CellInput, CellOutput, OperatorDisplay, OperatorReport, Stamped, Truth};

/// How long the sensors run before the robot starts, s.
pub const WARMUP_S: f64 = 0.5;

/// A commanded base that stood still at least this long starts a new drive
/// (and a new SLAM bias is drawn), s.
const NEW_DRIVE_AFTER_S: f64 = 0.5;

/// The simulated operator's side of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
enum HumanPhase {
    Select,
    ToolWalk { task: usize },
    ToolChange { task: usize, until_s: f64 },
    Walk { task: usize },
    WaitZone { task: usize },
    Work { task: usize, until_s: f64 },
    Done,
}

/// Where an intrusion of the operator into the robot's zone is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum IntrusionPhase {
    /// Walking to the robot.
    Going,
    /// Standing by it until then, s.
    Staying { until_s: f64 },
    /// Walking back to the interrupted work.
    Returning,
}

/// An intrusion under way: its phase, what the operator was doing, since when.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ActiveIntrusion {
    phase: IntrusionPhase,
    duration_s: f64,
    resume: HumanPhase,
    paused_at_s: f64,
}

/// How far from the base's edge an intruding operator stands, m.
const INTRUSION_STANDOFF_M: f64 = 0.6;

/// The simulated world (see the module's documentation).
pub struct SimWorld<'c> {
    cell: &'c Cell,
    options: SimOptions,
    rng: ChaCha8Rng,
    dt_s: f64,
    tick: u64,
    t_s: f64,
    // The robot.
    base: Base,
    pose_sensor: Sensor<Pose2>,
    slam_bias: Pose2,
    standing_s: f64,
    q: Vec<f64>,
    q_free: Vec<f64>,
    locked_joint: usize,
    chain: Chain,
    spheres: SphereModel,
    data: ChainData,
    placed: Vec<Sphere>,
    // The marker camera.
    camera: SyntheticCamera,
    blind_camera: SyntheticCamera,
    rays: RayCache,
    frame_no: u64,
    image: Option<(f64, GrayImage, Pose2)>,
    // The operator and the skeleton cameras.
    operator: SimOperator,
    human: HumanPhase,
    human_tool: Option<usize>,
    human_tool_change_s: f64,
    display: OperatorDisplay,
    reports: Vec<OperatorReport>,
    kinects: Vec<Sensor<[Point3<f64>; JOINT_COUNT]>>,
    kinect_from_world: Vec<Isometry3<f64>>,
    // The true joints in each Kinect's frame, worked out for `truth_pose`
    // on the first tick that Kinect samples it (None: not yet).
    kinect_truth: Vec<Option<[Point3<f64>; JOINT_COUNT]>>,
    last_frame_s: Vec<f64>,
    frames: Vec<SkeletonFrame>,
    // The true skeleton and its capsules, and the pose they were drawn for
    // (kept while the operator holds still: the same joints bit for bit).
    truth: SkeletonFrame,
    truth_pose: Option<ReachPose>,
    truth_caps: OperatorCapsules,
    gaze: Option<GazeSection>,
    gaze_misread: Vec<Option<usize>>,
    gazed_zone: Option<usize>,
    // Behaviours beyond the plan: the next of each to start, the intrusion under way.
    next_intrusion: usize,
    intrusion: Option<ActiveIntrusion>,
    next_reach: usize,
    // This tick's sensed values.
    base_pose: Option<Stamped<Pose2>>,
}

impl<'c> SimWorld<'c> {
    /// The world of `cell` at time 0, its sensors warmed up.
    pub fn new(cell: &'c Cell, options: &SimOptions) -> Result<Self, RunError> {
        let f = &cell.file;
        let inst = &cell.instance;
        let seed = options.seed.unwrap_or(f.sim.seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dt_s = 1.0 / f.robot.task.rate_hz;
        let (chain, spheres) = arm_model(cell)?;
        let arm: recell_kin::Robot = f.robot.arm.parse().map_err(|e| SetupError::field("robot.arm", e))?;
        let mut q = arm.home();
        if f.robot.lock_joint > 0 {
            q[f.robot.lock_joint - 1] = f.robot.lock_value_rad;
        }
        let q_free = cell.arm_home().map_err(SetupError::from)?;
        let base_model = BaseModel::by_name(&f.robot.base)
            .ok_or_else(|| SetupError::field("robot.base", format!("unknown base '{}'", f.robot.base)))?;
        let base = Base::new(base_model, cell.robot_start());
        let pose_sensor =
            Sensor::new(f.robot.nav.pose_sensor).map_err(|e| SetupError::field("robot.nav.pose_sensor", e))?;
        let camera = cell.marker_camera(seed ^ 0x5eed);
        let mut blind_camera = camera.clone();
        blind_camera.map.markers.clear();
        let o = &f.operator;
        let operator = SimOperator::new(
            Point2::new(o.start[0], o.start[1]),
            o.walk_speed_m_s * options.operator_speed_scale,
            o.corners.iter().map(|c| Point2::new(c[0], c[1])).collect(),
            Point2::new(f.workbench.center_m[0], f.workbench.center_m[1]),
            f.workbench.size_m,
        );
        let kinect_from_world: Vec<Isometry3<f64>> =
            f.kinects.iter().map(|k| k.world_from_camera().inverse()).collect();
        let kinects = f
            .kinects
            .iter()
            .map(|k| {
                let mut spec = k.sensor;
                spec.latency_s += options.faults.skeleton_extra_latency_s;
                if let Some(n) = options.skeleton_noise_m {
                    spec.noise_std = n;
                }
                Sensor::new(spec)
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| SetupError::field("kinect.sensor", e))?;
        let human_agent =
            inst.agents.iter().find(|a| a.kind == AgentKind::Human).ok_or(SetupError::NoAgent("human"))?;
        let gaze = options.gaze.or(f.gaze).filter(|g| g.enabled);
        let mut gaze_misread = vec![None; inst.tasks.len()];
        for m in gaze_misread.iter_mut() {
            if let Some(g) = gaze
                && rng.random::<f64>() >= g.accuracy
            {
                *m = Some(rng.random_range(0..inst.zones.len()));
            }
        }
        let data = ChainData::new(&chain);
        let placed = vec![Sphere::new(Point3::origin(), 0.0); spheres.spheres().len()];
        let n_kinects = kinects.len();
        let mut world = Self {
            cell,
            options: options.clone(),
            rng,
            dt_s,
            tick: 0,
            t_s: 0.0,
            base,
            pose_sensor,
            slam_bias: Pose2::new(0.0, 0.0, 0.0),
            standing_s: f64::INFINITY,
            q,
            q_free,
            locked_joint: f.robot.lock_joint,
            chain,
            spheres,
            data,
            placed,
            camera,
            blind_camera,
            rays: RayCache::new(),
            frame_no: 0,
            image: None,
            operator,
            human: HumanPhase::Select,
            human_tool: None,
            human_tool_change_s: human_agent.tool_change_s,
            display: OperatorDisplay::default(),
            reports: Vec::new(),
            kinects,
            kinect_truth: vec![None; kinect_from_world.len()],
            kinect_from_world,
            last_frame_s: vec![f64::NEG_INFINITY; n_kinects],
            frames: Vec::with_capacity(n_kinects),
            truth: SkeletonFrame::empty(0.0, 0),
            truth_pose: None,
            truth_caps: OperatorCapsules::none(0.0),
            gaze,
            gaze_misread,
            gazed_zone: None,
            next_intrusion: 0,
            intrusion: None,
            next_reach: 0,
            base_pose: None,
        };
        // The sensors run for a while before t = 0 so that the streams are
        // up when the robot starts: their clocks run WARMUP_S ahead.
        let warmup_ticks = (WARMUP_S / dt_s).ceil() as i64;
        for k in -warmup_ticks..0 {
            let t = k as f64 * dt_s;
            let truth = world.operator.skeleton_at(t);
            for (c, sensor) in world.kinects.iter_mut().enumerate() {
                let camera_from_world = world.kinect_from_world[c];
                sensor.update(t + WARMUP_S, &truth.joints.map(|p| camera_from_world * p), &mut world.rng);
            }
            world.pose_sensor.update(t + WARMUP_S, &world.base.pose, &mut world.rng);
        }
        Ok(world)
    }

    /// Now, s.
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// The control period, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The true base pose.
    pub fn base_pose(&self) -> Pose2 {
        self.base.pose
    }

    /// The arm's joint positions (all joints), rad.
    pub fn joint_positions(&self) -> &[f64] {
        &self.q
    }

    /// Whether the simulated operator has no tasks left.
    pub fn operator_done(&self) -> bool {
        self.human == HumanPhase::Done
    }

    /// Moves the operator to now and lets the sensors sample: what
    /// [`SimWorld::input`] then hands to the runtime.
    pub fn sense(&mut self) {
        let t = self.t_s;
        let dt = self.dt_s;
        self.operator.step(dt);
        if let Some(r) = self.options.behaviours.sudden_reaches.get(self.next_reach).copied()
            && t >= r.at_s
        {
            self.next_reach += 1;
            if let Some(tool) = self.tool_in_world() {
                self.operator.reach_suddenly(tool, t, r.extend_s, r.hold_s);
            }
        }
        // The true skeleton: drawn afresh only when the operator's pose changed.
        let motion = self.operator.motion_at(t);
        let extension = motion.extension(t);
        let pose = ReachPose::new(&motion, extension);
        if self.truth_pose != Some(pose) {
            self.truth = motion.skeleton_extended(t, extension);
            self.truth_caps = body_capsules(&FusedSkeleton::from_single(&self.truth), &self.cell.file.operator.body);
            self.truth_pose = Some(pose);
            self.kinect_truth.fill(None);
        }
        self.truth.time_s = t;
        self.truth_caps.time_s = t;
        let truth = &self.truth;
        let dropout = inside(&self.options.faults.skeleton_dropouts, t);
        self.frames.clear();
        for (c, (k, in_camera)) in self.kinects.iter_mut().zip(&mut self.kinect_truth).enumerate() {
            let camera_from_world = self.kinect_from_world[c];
            let in_camera_now = || *in_camera.get_or_insert_with(|| truth.joints.map(|p| camera_from_world * p));
            k.update_with(t + WARMUP_S, in_camera_now, &mut self.rng);
            if dropout {
                continue;
            }
            if let Some(r) = k.latest_ref(t + WARMUP_S) {
                let time_s = r.sampled_at_s - WARMUP_S;
                if time_s > self.last_frame_s[c] {
                    self.last_frame_s[c] = time_s;
                    self.frames.push(SkeletonFrame {
                        time_s,
                        camera: c as u32,
                        joints: r.value,
                        states: [TrackingState::Tracked; JOINT_COUNT],
                    });
                }
            }
        }

        // The base pose estimate: the localisation bias of this drive
        // (AMCL-class error), plus any injected jump.
        let mut pose_truth = self.base.pose;
        pose_truth.position += self.slam_bias.position.coords;
        pose_truth.heading_rad += self.slam_bias.heading_rad;
        for j in &self.options.faults.pose_jumps {
            if t >= j.t_s && t < j.t_s + j.duration_s {
                pose_truth.position.x += j.dx_m;
                pose_truth.position.y += j.dy_m;
            }
        }
        self.pose_sensor.update(t + WARMUP_S, &pose_truth, &mut self.rng);
        self.base_pose =
            self.pose_sensor.latest(t + WARMUP_S).map(|r| Stamped { t_s: r.sampled_at_s - WARMUP_S, value: r.value });

        // Gaze: the operator looks at where it will work next.
        let inst = &self.cell.instance;
        self.gazed_zone = self.gaze.and_then(|g| {
            let looking_at = match self.human {
                HumanPhase::Work { until_s, .. } if until_s - t <= g.lead_s => self.display.next,
                HumanPhase::ToolWalk { task }
                | HumanPhase::ToolChange { task, .. }
                | HumanPhase::Walk { task }
                | HumanPhase::WaitZone { task } => Some(task),
                _ => None,
            }?;
            Some(self.gaze_misread[looking_at].unwrap_or(inst.tasks[looking_at].zone))
        });
    }

    /// What the robot perceives this tick (after [`SimWorld::sense`]), with
    /// the answer to a plan request when the driver has one.
    pub fn input<'w>(&'w self, plan: Option<&'w PlanReply>) -> CellInput<'w> {
        let t = self.t_s;
        CellInput {
            t_s: t,
            base_pose: self.base_pose,
            joint_positions: Some(Stamped { t_s: t, value: &self.q }),
            skeletons: &self.frames,
            image: self.image.as_ref().map(|(t_s, image, pose)| CameraImage {
                t_s: *t_s,
                image,
                true_base_pose: Some(*pose),
            }),
            reports: &self.reports,
            gazed_zone: self.gazed_zone,
            plan,
            truth: Some(Truth { base_pose: self.base.pose, operator: &self.truth_caps }),
            driver_stop: None,
        }
    }

    /// The skeleton frames that arrived this tick (camera frames).
    pub fn skeleton_frames(&self) -> &[SkeletonFrame] {
        &self.frames
    }

    /// The base pose reading of this tick.
    pub fn sensed_base_pose(&self) -> Option<Stamped<Pose2>> {
        self.base_pose
    }

    /// The marker image taken for the last trigger, if not yet handed over.
    pub fn camera_image(&self) -> Option<&(f64, GrayImage, Pose2)> {
        self.image.as_ref()
    }

    /// The operator's reports of this tick.
    pub fn operator_reports(&self) -> &[OperatorReport] {
        &self.reports
    }

    /// Applies the runtime's commands: the base and the arm move, the
    /// operator reads the display, the camera takes the image it was asked
    /// for; then the clock advances one tick.
    pub fn apply(&mut self, out: &CellOutput) -> Result<(), RunError> {
        let t = self.t_s;
        let dt = self.dt_s;
        self.image = None;
        self.reports.clear();
        if out.camera_trigger {
            self.capture(t)?;
        }
        self.display = out.display;
        self.operator_decides(t);

        // The base: nobody may read its commands (a fault); a new drive
        // starts with a new localisation bias.
        let unread = inside(&self.options.faults.base_commands_unread, t);
        let cmd = if unread {
            PlanarTwist::STOP
        } else {
            PlanarTwist { v_m_s: out.base_v_m_s, omega_rad_s: out.base_omega_rad_s }
        };
        let moving = cmd.v_m_s.abs() > 1e-9 || cmd.omega_rad_s.abs() > 1e-9;
        if moving && self.standing_s >= NEW_DRIVE_AFTER_S {
            let s = self.cell.file.sim.slam_bias_std_m;
            let a = self.cell.file.sim.slam_bias_std_rad;
            self.slam_bias = Pose2::new(gauss(&mut self.rng) * s, gauss(&mut self.rng) * s, gauss(&mut self.rng) * a);
        }
        self.standing_s = if moving { 0.0 } else { self.standing_s + dt };
        self.base.step(&cmd, dt);
        // The arm's velocity controller integrates the commanded velocities.
        let n = out.arm_joints.min(self.q.len());
        for (i, (qi, v)) in self.q.iter_mut().zip(&out.arm_joint_velocities[..n]).enumerate() {
            if i + 1 != self.locked_joint {
                *qi += v * dt;
            }
        }
        self.tick += 1;
        self.t_s = self.tick as f64 * dt;
        Ok(())
    }

    /// Where the arm's tool is in the world now (None if its kinematics fail).
    fn tool_in_world(&mut self) -> Option<Point3<f64>> {
        let mut k = 0;
        for (i, v) in self.q.iter().enumerate() {
            if i + 1 != self.locked_joint {
                self.q_free[k] = *v;
                k += 1;
            }
        }
        forward_kinematics(&self.chain, &mut self.data, &self.q_free).ok()?;
        let world_from_arm = world_from_base(&self.base.pose) * self.cell.base_from_arm();
        Some(world_from_arm * self.data.base_from_tcp() * Point3::origin())
    }

    /// Runs the intrusion into the robot's zone (starting it when due):
    /// true while one is under way, and the operator then does nothing else.
    fn intrusion_step(&mut self, t: f64) -> bool {
        if self.intrusion.is_none() {
            let Some(i) = self.options.behaviours.intrusions.get(self.next_intrusion).copied() else {
                return false;
            };
            if t < i.at_s || self.human == HumanPhase::Done {
                return false;
            }
            self.next_intrusion += 1;
            let base = self.base.pose.position;
            let away = self.operator.position - base;
            let dir = if away.norm() > 1e-6 { away.normalize() } else { nalgebra::Vector2::x() };
            self.operator.walk_to(base + dir * (self.base.model.radius_m + INTRUSION_STANDOFF_M));
            self.intrusion = Some(ActiveIntrusion {
                phase: IntrusionPhase::Going,
                duration_s: i.duration_s,
                resume: self.human,
                paused_at_s: t,
            });
        }
        let Some(mut active) = self.intrusion else { return false };
        match active.phase {
            IntrusionPhase::Going if self.operator.arrived() => {
                let base = self.base.pose.position;
                self.operator.face(&base);
                active.phase = IntrusionPhase::Staying { until_s: t + active.duration_s };
            }
            IntrusionPhase::Staying { until_s } if t >= until_s => match active.resume {
                HumanPhase::Work { task, .. } => {
                    self.walk_to_spot(task);
                    active.phase = IntrusionPhase::Returning;
                }
                other => {
                    if matches!(other, HumanPhase::ToolWalk { .. } | HumanPhase::ToolChange { .. }) {
                        // The tool change was cut short: it starts again.
                        self.human_tool = None;
                    }
                    self.human = HumanPhase::Select;
                    self.intrusion = None;
                    return false;
                }
            },
            IntrusionPhase::Returning if self.operator.arrived() => {
                if let HumanPhase::Work { task, until_s } = active.resume {
                    let cell = self.cell;
                    let zone = cell.instance.tasks[task].zone;
                    let target =
                        cell.world_from_pack() * cell.zones[zone].operator_target_in_pack.unwrap_or(Point3::origin());
                    self.operator.start_work(target, t, cell.file.operator.reach_period_s);
                    self.human = HumanPhase::Work { task, until_s: until_s + (t - active.paused_at_s) };
                }
                self.intrusion = None;
                return false;
            }
            _ => {}
        }
        self.intrusion = Some(active);
        true
    }

    /// The marker camera's image now, with the arm's links and the operator
    /// hiding the markers they cover.
    fn capture(&mut self, t: f64) -> Result<(), RunError> {
        let mut k = 0;
        for (i, v) in self.q.iter().enumerate() {
            if i + 1 != self.locked_joint {
                self.q_free[k] = *v;
                k += 1;
            }
        }
        forward_kinematics(&self.chain, &mut self.data, &self.q_free).map_err(|e| RunError::World(e.to_string()))?;
        let world_from_base_true = world_from_base(&self.base.pose);
        let world_from_arm = world_from_base_true * self.cell.base_from_arm();
        self.spheres.place(&self.data, &world_from_arm, &mut self.placed);
        let operator: Vec<_> = self.truth_caps.iter_valid().map(|(_, c)| *c).collect();
        let in_the_way = occluding_balls(&self.placed, &operator);
        let cam = if inside(&self.options.faults.marker_loss, t) { &self.blind_camera } else { &self.camera };
        self.frame_no += 1;
        let image = cam
            .capture_occluded_cached(&mut self.rays, &world_from_base_true, &in_the_way, self.frame_no)
            .map_err(|e| RunError::World(format!("marker camera: {e}")))?;
        self.image = Some((t, image, self.base.pose));
        Ok(())
    }

    /// The simulated operator follows the display: walks to the next
    /// task's spot (by the tool board when it needs another tool), waits
    /// until the task may start, reports it started, works, reports it done.
    fn operator_decides(&mut self, t: f64) {
        let cell = self.cell;
        let inst = &cell.instance;
        let o = &cell.file.operator;
        let display = self.display;
        if self.intrusion_step(t) {
            return;
        }
        loop {
            // A new plan may change the operator's next task on the way.
            if let HumanPhase::ToolWalk { task }
            | HumanPhase::ToolChange { task, .. }
            | HumanPhase::Walk { task }
            | HumanPhase::WaitZone { task } = self.human
                && display.next != Some(task)
            {
                self.human = HumanPhase::Select;
            }
            match self.human {
                HumanPhase::Select => match display.next {
                    None if display.current.is_none() => {
                        self.human = HumanPhase::Done;
                        self.operator.stand();
                    }
                    None => break,
                    Some(task) => {
                        let tool = inst.tasks[task].mode(AgentKind::Human).map(|m| m.tool);
                        self.human = if tool.is_some() && tool != self.human_tool {
                            self.human_tool = tool;
                            match o.tool_board {
                                Some(b) => {
                                    self.operator.walk_to(Point2::new(b[0], b[1]));
                                    HumanPhase::ToolWalk { task }
                                }
                                None => HumanPhase::ToolChange { task, until_s: t + self.human_tool_change_s },
                            }
                        } else {
                            self.walk_to_spot(task);
                            HumanPhase::Walk { task }
                        };
                    }
                },
                HumanPhase::ToolWalk { task } if self.operator.arrived() => {
                    self.human = HumanPhase::ToolChange { task, until_s: t + self.human_tool_change_s };
                }
                HumanPhase::ToolChange { task, until_s } if t >= until_s => {
                    self.walk_to_spot(task);
                    self.human = HumanPhase::Walk { task };
                }
                HumanPhase::Walk { task } if self.operator.arrived() => self.human = HumanPhase::WaitZone { task },
                HumanPhase::WaitZone { task } if display.may_start => {
                    self.reports.push(OperatorReport::Started(inst.tasks[task].id.clone()));
                    let zone = inst.tasks[task].zone;
                    let target =
                        cell.world_from_pack() * cell.zones[zone].operator_target_in_pack.unwrap_or(Point3::origin());
                    self.operator.start_work(target, t, o.reach_period_s);
                    let d = inst.tasks[task].mode(AgentKind::Human).map_or(0.0, |m| m.duration_s);
                    self.human = HumanPhase::Work { task, until_s: t + d * self.options.operator_work_scale };
                }
                HumanPhase::Work { task, until_s } if t >= until_s => {
                    self.reports.push(OperatorReport::Done(inst.tasks[task].id.clone()));
                    self.operator.stand();
                    // The display shows this task as current until the runtime
                    // reads the report; the next one is already known.
                    self.human = HumanPhase::Select;
                }
                _ => break,
            }
        }
    }

    fn walk_to_spot(&mut self, task: usize) {
        let zone = self.cell.instance.tasks[task].zone;
        if let Some(spot) = self.cell.zones[zone].operator_spot {
            self.operator.walk_to(spot);
        }
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
