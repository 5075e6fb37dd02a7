//! The gaze-following controller of section 4.3.3 for the UR5 CB3.
//!
//! Each tick ([`GazeFollower::step`], no I/O, no allocation):
//!
//! 1. Mode from the gaze: a fresh gaze point inside the workspace sphere
//!    (1 m about the shoulder) is followed; a point outside it, or a gaze
//!    off the work plane, sends the arm home; stale or missing gaze data
//!    stops it. A point beyond the arm's reach at the work height is
//!    followed to the nearest point within reach. Following stops (holds) once the TCP is within the stop
//!    distance (40 mm) of the target and resumes beyond `resume_distance_m`.
//! 2. Following: the TCP speed is a smooth profile of the distance,
//!    `v(d) = v_max tanh(d / d_ramp)`, capped at `v_max`
//!    (0.35 m/s), along the target direction in the xy plane; z is held at
//!    the work height and the orientation at the home orientation by
//!    proportional terms. The commanded TCP velocity changes by at most
//!    `max_tcp_accel_m_s2 · dt` per tick.
//! 3. Twist to joint velocities through the geometric Jacobian,
//!    `q̇ = J⁻¹ [v; ω]` (eq. 4.16 without the print's stray transpose),
//!    solved by damped least squares so that it stays bounded near
//!    singularities.
//! 4. Homing: joint-space proportional motion to the home pose.
//! 5. Limits on every command: joint acceleration, joint speed, position
//!    limits (the speed towards a limit never exceeds what braking at the
//!    acceleration limit can stop), and finally the TCP speed cap on
//!    `|J_v q̇|`.

use nalgebra::{Point3, Rotation3, UnitQuaternion, Vector3, Vector6};
use recell_kin::{Chain, ChainData, DampingSchedule, Jacobian, dls_solve, forward_kinematics, tcp_jacobian};
use serde::{Deserialize, Serialize};

use crate::GazeError;

/// Number of joints of the UR5.
pub const DOF: usize = 6;

/// What the gaze pipeline gives the controller this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GazeInput {
    /// A fresh gaze point in the base frame.
    Point(Point3<f64>),
    /// Fresh data, but the operator looks away from the work plane.
    Away,
    /// No valid gaze sample recently: stop.
    Stale,
}

/// Controller state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// At home, waiting for the gaze to enter the workspace.
    Waiting,
    /// Moving the TCP towards the gaze point.
    Tracking,
    /// Within the stop distance of the gaze point: at rest.
    Holding,
    /// Going back to the home pose (the gaze left the workspace).
    Homing,
    /// Stopped for lack of fresh gaze data.
    Stopped,
}

/// Parameters of the controller (section 4.3.3; eq. 4.16 as in docs/errata.md,
/// "Gaze-following inverse kinematics").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FollowerConfig {
    /// Workspace sphere radius about the shoulder, m (1.0: 850 mm reach plus the RG2).
    pub workspace_radius_m: f64,
    /// Horizontal reach about the shoulder at the work height, m (0.80 for
    /// the UR5 with the RG2 pointing down: beyond 0.82 m the arm can no
    /// longer hold the work height and the orientation, and damped least
    /// squares let the TCP rise by 0.3–0.45 m). A gaze point inside the
    /// workspace sphere but beyond this is followed to the nearest point
    /// within it.
    pub reach_m: f64,
    /// The TCP stops within this distance of the target, m (0.04).
    pub stop_distance_m: f64,
    /// Following resumes when the target is farther than this, m.
    pub resume_distance_m: f64,
    /// TCP speed cap, m/s (0.35).
    pub max_tcp_speed_m_s: f64,
    /// Fraction of the cap kept in reserve: the command `|J_v q̇|` is
    /// limited to `(1 − margin) v_max` because the Jacobian changes within a
    /// tick and the arm's actual speed over the tick can be a little higher
    /// than the command's (0.3 % seen at 125 Hz near the joint limits).
    pub tcp_speed_margin: f64,
    /// Largest change of the commanded TCP velocity, m/s².
    pub max_tcp_accel_m_s2: f64,
    /// Distance scale of the speed profile, m.
    pub speed_ramp_m: f64,
    /// Gain holding the work height, 1/s.
    pub z_gain_per_s: f64,
    /// Gain holding the home orientation, 1/s.
    pub orientation_gain_per_s: f64,
    /// Cap of the orientation-holding angular speed, rad/s.
    pub max_angular_speed_rad_s: f64,
    /// Home pose, rad: (−180°, −70°, −100°, −90°, 90°, 0°).
    pub home_q: [f64; DOF],
    /// Joint-space gain towards home, 1/s.
    pub home_gain_per_s: f64,
    /// Home is reached when every joint is this close, rad.
    pub home_tolerance_rad: f64,
    /// Fraction of each joint's speed limit the controller may use.
    pub joint_speed_fraction: f64,
    /// Largest joint acceleration, rad/s².
    pub max_joint_accel_rad_s2: f64,
    /// Soft lower joint limits (intersected with the chain's), rad.
    pub q_min: [f64; DOF],
    /// Soft upper joint limits (intersected with the chain's), rad.
    pub q_max: [f64; DOF],
    /// Damping of the Jacobian inverse.
    pub damping: DampingSchedule,
}

/// The UR5 gaze experiments' home pose, rad.
pub fn ur5_home_q() -> [f64; DOF] {
    [-180.0_f64, -70.0, -100.0, -90.0, 90.0, 0.0].map(f64::to_radians)
}

impl Default for FollowerConfig {
    fn default() -> Self {
        Self {
            workspace_radius_m: 1.0,
            reach_m: 0.80,
            stop_distance_m: 0.04,
            resume_distance_m: 0.05,
            max_tcp_speed_m_s: 0.35,
            tcp_speed_margin: 0.01,
            max_tcp_accel_m_s2: 1.0,
            speed_ramp_m: 0.1,
            z_gain_per_s: 2.0,
            orientation_gain_per_s: 2.0,
            max_angular_speed_rad_s: 0.5,
            home_q: ur5_home_q(),
            home_gain_per_s: 1.5,
            home_tolerance_rad: 0.01,
            joint_speed_fraction: 0.5,
            max_joint_accel_rad_s2: 3.0,
            q_min: [f64::NEG_INFINITY; DOF],
            q_max: [f64::INFINITY; DOF],
            damping: DampingSchedule::default(),
        }
    }
}

/// What one tick commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerOutput {
    /// Joint velocities to send, rad/s.
    pub qdot: [f64; DOF],
    /// Mode after this tick.
    pub mode: Mode,
    /// TCP position at the measured q, base frame.
    pub tcp: Point3<f64>,
    /// Commanded TCP linear speed `|J_v q̇|`, m/s.
    pub tcp_speed_m_s: f64,
    /// Distance from the TCP to the gaze point (taken within reach), when
    /// there is one, m.
    pub distance_m: Option<f64>,
}

/// The gaze-following controller: model, parameters and state.
#[derive(Debug, Clone)]
pub struct GazeFollower {
    chain: Chain,
    config: FollowerConfig,
    data: ChainData,
    jacobian: Jacobian,
    shoulder: Point3<f64>,
    base_from_tcp_home_rotation: Rotation3<f64>,
    work_z: f64,
    q_low: [f64; DOF],
    q_high: [f64; DOF],
    qdot_max: [f64; DOF],
    mode: Mode,
    last_qdot: [f64; DOF],
    last_tcp_velocity: Vector3<f64>,
}

impl GazeFollower {
    /// A controller for a 6-dof chain (the UR5 with its tool). The work
    /// height and orientation are those of the TCP at the home pose.
    pub fn new(chain: Chain, config: FollowerConfig) -> Result<Self, GazeError> {
        if chain.dof() != DOF {
            return Err(GazeError::BadConfig { field: "chain", reason: format!("{} joints, need {DOF}", chain.dof()) });
        }
        let positive = [
            ("workspace_radius_m", config.workspace_radius_m),
            ("reach_m", config.reach_m),
            ("stop_distance_m", config.stop_distance_m),
            ("max_tcp_speed_m_s", config.max_tcp_speed_m_s),
            ("max_tcp_accel_m_s2", config.max_tcp_accel_m_s2),
            ("speed_ramp_m", config.speed_ramp_m),
            ("joint_speed_fraction", config.joint_speed_fraction),
            ("max_joint_accel_rad_s2", config.max_joint_accel_rad_s2),
            ("home_tolerance_rad", config.home_tolerance_rad),
        ];
        for (field, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(GazeError::BadConfig { field, reason: format!("{v} must be positive") });
            }
        }
        if !(0.0..0.5).contains(&config.tcp_speed_margin) {
            return Err(GazeError::BadConfig { field: "tcp_speed_margin", reason: "must be in [0, 0.5)".into() });
        }
        if config.resume_distance_m < config.stop_distance_m {
            return Err(GazeError::BadConfig {
                field: "resume_distance_m",
                reason: "must be at least stop_distance_m".into(),
            });
        }
        let mut q_low = [0.0; DOF];
        let mut q_high = [0.0; DOF];
        let mut qdot_max = [0.0; DOF];
        for (i, l) in chain.free_limits().enumerate() {
            q_low[i] = l.lower.max(config.q_min[i]);
            q_high[i] = l.upper.min(config.q_max[i]);
            qdot_max[i] = l.velocity * config.joint_speed_fraction.min(1.0);
            if !(q_low[i] <= config.home_q[i] && config.home_q[i] <= q_high[i]) {
                return Err(GazeError::BadConfig {
                    field: "home_q",
                    reason: format!("joint {} home {} outside [{}, {}]", i + 1, config.home_q[i], q_low[i], q_high[i]),
                });
            }
        }
        let mut data = ChainData::new(&chain);
        forward_kinematics(&chain, &mut data, &config.home_q)?;
        let home = *data.base_from_tcp_matrix();
        let shoulder = Point3::from(data.base_from_link_matrix(1).translation.vector);
        Ok(Self {
            chain,
            config,
            data,
            jacobian: Jacobian::zeros(),
            shoulder,
            base_from_tcp_home_rotation: home.rotation,
            work_z: home.translation.vector.z,
            q_low,
            q_high,
            qdot_max,
            mode: Mode::Waiting,
            last_qdot: [0.0; DOF],
            last_tcp_velocity: Vector3::zeros(),
        })
    }

    /// The parameters.
    pub fn config(&self) -> &FollowerConfig {
        &self.config
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Centre of the workspace sphere (the shoulder), base frame.
    pub fn shoulder(&self) -> Point3<f64> {
        self.shoulder
    }

    /// Height at which the TCP moves (home TCP height), m.
    pub fn work_z(&self) -> f64 {
        self.work_z
    }

    /// The effective joint limits (chain ∩ soft limits).
    pub fn joint_limits(&self) -> ([f64; DOF], [f64; DOF]) {
        (self.q_low, self.q_high)
    }

    /// Whether `point` lies in the workspace sphere.
    pub fn in_workspace(&self, point: &Point3<f64>) -> bool {
        (point - self.shoulder).norm() <= self.config.workspace_radius_m
    }

    /// The point the TCP goes to for a gaze point in the workspace: the
    /// gaze point, or, beyond [`FollowerConfig::reach_m`] from the shoulder
    /// horizontally, the point at that reach in its direction.
    pub fn within_reach(&self, target: &Point3<f64>) -> Point3<f64> {
        let (dx, dy) = (target.x - self.shoulder.x, target.y - self.shoulder.y);
        let r = dx.hypot(dy);
        if r <= self.config.reach_m {
            return *target;
        }
        let k = self.config.reach_m / r;
        Point3::new(self.shoulder.x + k * dx, self.shoulder.y + k * dy, target.z)
    }

    /// The speed profile: commanded TCP speed at distance `d` from the
    /// target, `v_max tanh(d / d_ramp)`. It is still positive at the stop
    /// distance, so the TCP does enter the stop volume (a profile that
    /// vanished there would only approach it), and then decelerates at the
    /// acceleration limit: at 40 mm, 0.13 m/s stops within 9 mm.
    pub fn profile_speed(&self, distance_m: f64) -> f64 {
        let c = &self.config;
        (c.max_tcp_speed_m_s * (distance_m.max(0.0) / c.speed_ramp_m).tanh()).min(c.max_tcp_speed_m_s)
    }

    /// One control tick: measured joint positions `q` and the gaze input;
    /// returns the joint velocities to command for the next `dt` seconds.
    /// A non-finite `q` commands zero velocity. Allocation-free.
    // Per-joint arrays (q, limits, speeds) are indexed in parallel.
    #[allow(clippy::needless_range_loop)]
    pub fn step(&mut self, q: &[f64; DOF], gaze: GazeInput, dt: f64) -> FollowerOutput {
        let stop = FollowerOutput {
            qdot: [0.0; DOF],
            mode: Mode::Stopped,
            tcp: Point3::origin(),
            tcp_speed_m_s: 0.0,
            distance_m: None,
        };
        if !(dt > 0.0 && dt.is_finite()) || forward_kinematics(&self.chain, &mut self.data, q).is_err() {
            self.mode = Mode::Stopped;
            self.last_qdot = [0.0; DOF];
            self.last_tcp_velocity = Vector3::zeros();
            return stop;
        }
        // Cannot fail after a successful FK on the same chain.
        let _ = tcp_jacobian(&self.chain, &self.data, &mut self.jacobian);
        let tcp_pose = *self.data.base_from_tcp_matrix();
        let tcp = Point3::from(tcp_pose.translation.vector);
        let c = self.config;

        // 1. Mode.
        let at_home = q.iter().zip(&c.home_q).all(|(a, b)| (a - b).abs() <= c.home_tolerance_rad);
        let mut distance = None;
        self.mode = match gaze {
            GazeInput::Stale => Mode::Stopped,
            GazeInput::Away => self.leave_mode(at_home),
            GazeInput::Point(target) if !self.in_workspace(&target) => self.leave_mode(at_home),
            GazeInput::Point(target) => {
                let d = (self.within_reach(&target) - tcp).norm();
                distance = Some(d);
                let holding = matches!(self.mode, Mode::Holding);
                if d <= c.stop_distance_m || (holding && d <= c.resume_distance_m) {
                    Mode::Holding
                } else {
                    Mode::Tracking
                }
            }
        };

        // 2.–4. Desired joint velocities per mode.
        let mut qdot = [0.0; DOF];
        match (self.mode, gaze) {
            (Mode::Tracking | Mode::Holding, GazeInput::Point(target)) => {
                let mut planar = self.within_reach(&target) - tcp;
                planar.z = 0.0;
                let d = distance.unwrap_or(0.0);
                let speed = if self.mode == Mode::Tracking { self.profile_speed(d) } else { 0.0 };
                let along = if planar.norm() > 1e-9 { planar.normalize() * speed } else { Vector3::zeros() };
                let mut v_desired = along + Vector3::z() * c.z_gain_per_s * (self.work_z - tcp.z);
                let norm = v_desired.norm();
                if norm > c.max_tcp_speed_m_s {
                    v_desired *= c.max_tcp_speed_m_s / norm;
                }
                // Acceleration limit of the commanded TCP velocity.
                let mut change = v_desired - self.last_tcp_velocity;
                let max_change = c.max_tcp_accel_m_s2 * dt;
                if change.norm() > max_change {
                    change *= max_change / change.norm();
                }
                let v = self.last_tcp_velocity + change;
                // Orientation held at home: ω = k log(R_home Rᵀ).
                // Through a quaternion: a matrix's axis-angle is NaN when
                // rounding puts its trace just past 3.
                let error = UnitQuaternion::from_rotation_matrix(
                    &(self.base_from_tcp_home_rotation * tcp_pose.rotation.inverse()),
                )
                .scaled_axis();
                let mut w = error * c.orientation_gain_per_s;
                if w.norm() > c.max_angular_speed_rad_s {
                    w *= c.max_angular_speed_rad_s / w.norm();
                }
                let twist = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
                dls_solve(&self.jacobian, DOF, &twist, c.damping, &mut qdot);
                if qdot.iter().any(|v| !v.is_finite()) {
                    qdot = [0.0; DOF];
                }
            }
            (Mode::Homing, _) => {
                for i in 0..DOF {
                    qdot[i] = c.home_gain_per_s * (c.home_q[i] - q[i]);
                }
            }
            // Waiting, Stopped (and Holding without a point, which the mode
            // logic never produces): come to rest.
            _ => {}
        }

        // 5. Limits.
        for i in 0..DOF {
            // Joint acceleration.
            let max_change = c.max_joint_accel_rad_s2 * dt;
            qdot[i] = qdot[i].clamp(self.last_qdot[i] - max_change, self.last_qdot[i] + max_change);
        }
        // Joint speed: scale all joints together to keep the direction.
        let mut scale: f64 = 1.0;
        for i in 0..DOF {
            if qdot[i].abs() > self.qdot_max[i] {
                scale = scale.min(self.qdot_max[i] / qdot[i].abs());
            }
        }
        for v in &mut qdot {
            *v *= scale;
        }
        // Position limits: never faster towards a limit than braking at the
        // acceleration limit allows, never past it within this tick.
        for i in 0..DOF {
            let room_up = (self.q_high[i] - q[i]).max(0.0);
            let room_down = (q[i] - self.q_low[i]).max(0.0);
            let up = (room_up / dt).min((2.0 * c.max_joint_accel_rad_s2 * room_up).sqrt());
            let down = (room_down / dt).min((2.0 * c.max_joint_accel_rad_s2 * room_down).sqrt());
            qdot[i] = qdot[i].clamp(-down, up);
        }
        // TCP speed cap, last: scaling down keeps every limit above.
        let mut v_tcp = Vector3::zeros();
        for (i, &v) in qdot.iter().enumerate() {
            v_tcp += self.jacobian.fixed_view::<3, 1>(0, i) * v;
        }
        let mut tcp_speed = v_tcp.norm();
        let cap = c.max_tcp_speed_m_s * (1.0 - c.tcp_speed_margin);
        if tcp_speed > cap {
            let s = cap / tcp_speed;
            for v in &mut qdot {
                *v *= s;
            }
            v_tcp *= s;
            tcp_speed = cap;
        }
        if self.mode == Mode::Homing && at_home && qdot.iter().all(|v| v.abs() < 1e-3) {
            self.mode = Mode::Waiting;
        }
        self.last_qdot = qdot;
        self.last_tcp_velocity = v_tcp;
        FollowerOutput { qdot, mode: self.mode, tcp, tcp_speed_m_s: tcp_speed, distance_m: distance }
    }

    /// Mode when the gaze is outside the workspace or off the plane.
    fn leave_mode(&self, at_home: bool) -> Mode {
        if at_home && matches!(self.mode, Mode::Waiting | Mode::Homing) && self.last_qdot.iter().all(|v| v.abs() < 1e-3)
        {
            Mode::Waiting
        } else {
            Mode::Homing
        }
    }
}
