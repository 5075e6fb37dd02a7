//! Speed and separation monitoring on a base run: every base command passes
//! through recell-arm's [`SafetySupervisor::check_base`] between the
//! controller and the wheels.
//!
//! Per tick the guard sees what the controller saw (the pose estimate and
//! the newest person readings, never the truth) and, for the person whose
//! separation margin is smallest, gives the supervisor
//!
//! - the separation: centre distance minus the base and person radii;
//! - the commanded closing speed: `v · (heading · unit(person − base))`;
//! - the person's measured speed towards the base, from readings up to
//!   [`SPEED_WINDOW`] frames apart (a 1 cm-noise Kinect at 30 Hz gives
//!   ±0.4 m/s frame to frame, ±0.1 m/s over four frames);
//! - the sampling time of the reading (stale data stops the base).
//!
//! A slow-down scales the linear speed and the yaw rate alike (the base
//! keeps its path, slower; scaling only the speed would shrink the turning
//! radius and make the base orbit). On a separation stop the yaw rate is
//! kept: turning in place moves no point of a circular footprint towards
//! anyone, and it is how the field turns the base away. On stale or
//! non-finite data both are zeroed. Until every person has
//! been seen once the base is held (the sensors are starting), which is not
//! counted as a protective stop.
//!
//! Defaults derived from the scenario's sensors (ISO/TS 15066 wants the
//! reaction time to include sensing): reaction time `T_r` = people-sensor
//! latency + one frame + one control tick; maximum data age = latency + two
//! frames (one lost frame tolerated) + one tick; base stopping = 50 ms then
//! the base model's acceleration limit; `Z_d` = max(0.032 m, 3σ of the
//! people sensor), `Z_r` = 3σ of the pose sensor (at least 2 mm).

use nalgebra::{Point2, Vector2};
use recell_arm::ssm::protective_separation;
use recell_arm::{HumanSpeedModel, SafetySupervisor, SsmParams, StopReason, StoppingModel, SupervisorParams, Verdict};
use recell_nav::{PersonEstimate, PlanarTwist, Pose2};
use serde::{Deserialize, Serialize};

use crate::base::BaseModel;
use crate::scenario::ScenarioError;
use crate::sensor::SensorSpec;

/// Frames between the two readings the person's speed is measured from.
pub const SPEED_WINDOW: usize = 4;

/// The `[supervisor]` table of a base scenario: off unless `enabled`; every
/// other field overrides a default derived from the sensors (module docs).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorSpec {
    /// Route the base's commands through the supervisor.
    #[serde(default)]
    pub enabled: bool,
    /// Person data older than this stops the base, s.
    #[serde(default)]
    pub max_operator_age_s: Option<f64>,
    /// Reaction time T_r of the separation distance, s.
    #[serde(default)]
    pub reaction_time_s: Option<f64>,
    /// Measured person speed (default, floor 0) or ISO 13855's constants.
    #[serde(default)]
    pub human_speed: Option<HumanSpeedModel>,
    /// How the base stops.
    #[serde(default)]
    pub base_stopping: Option<StoppingModel>,
    /// Operator sensing uncertainty Z_d, m.
    #[serde(default)]
    pub sensing_uncertainty_m: Option<f64>,
}

impl SupervisorSpec {
    /// The supervisor's parameters for a run at `rate_hz` with these sensors.
    pub fn params(&self, rate_hz: f64, people: &SensorSpec, pose: &SensorSpec, base: &BaseModel) -> SupervisorParams {
        let mut p = SupervisorParams::default();
        let frame = 1.0 / people.rate_hz;
        let tick = 1.0 / rate_hz;
        p.ssm.reaction_time_s = self.reaction_time_s.unwrap_or(people.latency_s + frame + tick);
        p.max_operator_age_s = self.max_operator_age_s.unwrap_or(people.latency_s + 2.0 * frame + tick);
        if let Some(h) = self.human_speed {
            p.ssm.human_speed = h;
        }
        p.base_stopping =
            self.base_stopping.unwrap_or(StoppingModel { latency_s: 0.05, deceleration_m_s2: base.accel_max_m_s2 });
        p.ssm.sensing_uncertainty_m =
            self.sensing_uncertainty_m.unwrap_or(p.ssm.sensing_uncertainty_m.max(3.0 * people.noise_std));
        p.ssm.robot_uncertainty_m = p.ssm.robot_uncertainty_m.max(3.0 * pose.noise_std);
        // The run keeps counts, not the decision log.
        p.log_capacity = 1;
        p
    }
}

/// Readings of one person kept for the speed estimate.
#[derive(Debug, Clone, Copy)]
struct PersonHistory {
    /// The last `SPEED_WINDOW + 1` readings, a ring: `frames[next]` is the
    /// oldest once it is full, `frames[0]` the oldest before.
    frames: [PersonEstimate; SPEED_WINDOW + 1],
    /// Readings received, up to `SPEED_WINDOW + 1`.
    count: usize,
    next: usize,
    /// The newest reading (valid when `count > 0`).
    newest: PersonEstimate,
    /// The person's velocity from the oldest to the newest kept reading
    /// (`None` until two readings with a positive time between them).
    velocity: Option<Vector2<f64>>,
}

impl PersonHistory {
    const EMPTY: Self = Self {
        frames: [PersonEstimate { position: Point2::new(0.0, 0.0), sampled_at_s: f64::NAN }; SPEED_WINDOW + 1],
        count: 0,
        next: 0,
        newest: PersonEstimate { position: Point2::new(0.0, 0.0), sampled_at_s: f64::NAN },
        velocity: None,
    };

    /// Keeps `e` when it is newer than the newest reading; returns whether it was.
    fn push(&mut self, e: &PersonEstimate) -> bool {
        let newer = self.count == 0 || e.sampled_at_s > self.newest.sampled_at_s;
        if !newer {
            return false;
        }
        self.frames[self.next] = *e;
        self.next = if self.next == SPEED_WINDOW { 0 } else { self.next + 1 };
        self.count = (self.count + 1).min(SPEED_WINDOW + 1);
        self.newest = *e;
        let old = if self.count > SPEED_WINDOW { self.frames[self.next] } else { self.frames[0] };
        let dt = e.sampled_at_s - old.sampled_at_s;
        self.velocity = (dt > 0.0).then(|| (e.position - old.position) / dt);
        true
    }
}

/// What the guard derives from one person's readings and the base position
/// estimate: both change at their sensors' rates (30 Hz and 20 Hz), slower
/// than the 60 Hz ticks, so these are computed when one of them changed and
/// reused, bitwise the same numbers, on the ticks in between.
#[derive(Debug, Clone, Copy)]
struct PersonGeometry {
    /// Whether the numbers below belong to the current readings (cleared
    /// when a reading arrives).
    valid: bool,
    /// The base position estimate they were computed at.
    base: Point2<f64>,
    /// Centre distance minus the base and person radii, m.
    separation_m: f64,
    /// Unit vector from the base to the person (`None` when the centres
    /// coincide: no closing speed then).
    toward: Option<Vector2<f64>>,
    /// The person's measured speed towards the base: the velocity from the
    /// oldest to the newest kept reading (up to [`SPEED_WINDOW`] frames
    /// apart) along `−toward`, at least 0 (0 until two readings exist), m/s.
    approach_m_s: f64,
}

impl PersonGeometry {
    const NONE: Self = Self {
        valid: false,
        base: Point2::new(f64::NAN, f64::NAN),
        separation_m: f64::NAN,
        toward: None,
        approach_m_s: 0.0,
    };

    /// Whether the geometry was computed at `base` (bitwise) from the
    /// current readings.
    fn holds_at(&self, base: &Point2<f64>) -> bool {
        self.valid && self.base.x.to_bits() == base.x.to_bits() && self.base.y.to_bits() == base.y.to_bits()
    }
}

/// The supervisor and what it needs between ticks. Built once per run;
/// [`BaseGuard::guard`] allocates nothing.
#[derive(Debug, Clone)]
pub struct BaseGuard {
    /// Boxed: the supervisor keeps every body's capsules for several frames
    /// (tens of kilobytes), and the guard and its world are moved by value.
    supervisor: Box<SafetySupervisor>,
    base_radius_m: f64,
    person_radii_m: Vec<f64>,
    history: Vec<PersonHistory>,
    geometry: Vec<PersonGeometry>,
    /// How many people have been seen at least once.
    seen: usize,
    holding_ticks: u64,
    /// The estimated heading whose unit vector is `direction` (the pose
    /// estimate changes at its sensor's rate, slower than the ticks).
    heading_rad: f64,
    direction: Vector2<f64>,
    /// Consult the supervisor on every tick, also where its verdict is
    /// certainly a pass (see [`BaseGuard::guard`]); off by default.
    pub consult_every_tick: bool,
    fast_passes: u64,
    /// The separation monitor with the base's stopping model (as
    /// `check_base` uses it).
    base_ssm: SsmParams,
    /// The supervisor's data-age limit and approach tolerance (its
    /// parameters do not change after construction).
    max_operator_age_s: f64,
    approach_tolerance_m_s: f64,
}

impl BaseGuard {
    /// A guard for a base of `base_radius_m` among people of these radii.
    pub fn new(
        params: SupervisorParams,
        base_radius_m: f64,
        person_radii_m: Vec<f64>,
        source_name: &str,
    ) -> Result<Self, ScenarioError> {
        // Boxed straight from the constructor's result: an error mapped
        // before boxing would copy the supervisor twice more.
        let supervisor = match SafetySupervisor::new(params) {
            Ok(s) => Box::new(s),
            Err(e) => {
                return Err(ScenarioError::Invalid {
                    source_name: source_name.into(),
                    field: "supervisor".into(),
                    message: e.to_string(),
                });
            }
        };
        Ok(Self {
            supervisor,
            base_radius_m,
            history: vec![PersonHistory::EMPTY; person_radii_m.len()],
            geometry: vec![PersonGeometry::NONE; person_radii_m.len()],
            seen: 0,
            person_radii_m,
            holding_ticks: 0,
            heading_rad: f64::NAN,
            direction: Vector2::zeros(),
            consult_every_tick: false,
            fast_passes: 0,
            base_ssm: SsmParams { stopping: params.base_stopping, ..params.ssm },
            max_operator_age_s: params.max_operator_age_s,
            approach_tolerance_m_s: params.approach_tolerance_m_s,
        })
    }

    /// The supervisor (its counts: protective stops, stop and limited ticks).
    pub fn supervisor(&self) -> &SafetySupervisor {
        &self.supervisor
    }

    /// Ticks passed without consulting the supervisor (its verdict would
    /// have been a pass).
    pub fn fast_passes(&self) -> u64 {
        self.fast_passes
    }

    /// Ticks the base was held because a person had not been seen yet.
    pub fn holding_ticks(&self) -> u64 {
        self.holding_ticks
    }

    /// Checks `cmd` at `now_s` given the pose estimate and the person
    /// readings the controller used; returns the command to apply and the
    /// supervisor's verdict and reason (None when it was not consulted: no
    /// people, no pose — the controller already stops — or a person not seen
    /// yet). The decision with its terms is the supervisor's last log entry.
    ///
    /// Fast path: when the supervisor is not in a stop, the reading is fresh
    /// and finite, and the base is not closing in or the protective distance
    /// at the commanded closing speed is below the separation (with a 1 µm
    /// margin for round-off), the supervisor's verdict can only be a pass,
    /// so the command goes through without it (nothing it counts changes;
    /// the pass is not logged). A test checks the two paths agree.
    pub fn guard(
        &mut self,
        now_s: f64,
        pose: Option<&Pose2>,
        people: &[Option<PersonEstimate>],
        cmd: PlanarTwist,
    ) -> (PlanarTwist, Option<(Verdict, StopReason)>) {
        self.guard_with_direction(now_s, pose, None, people, cmd)
    }

    /// [`BaseGuard::guard`] with the unit vector of the pose's heading
    /// given when the caller has it (it must be bitwise
    /// `pose.direction()`; `None` computes it), to save a sine and cosine.
    #[inline]
    pub fn guard_with_direction(
        &mut self,
        now_s: f64,
        pose: Option<&Pose2>,
        direction: Option<Vector2<f64>>,
        people: &[Option<PersonEstimate>],
        cmd: PlanarTwist,
    ) -> (PlanarTwist, Option<(Verdict, StopReason)>) {
        let Some(pose) = pose else { return (cmd, None) };
        for ((h, g), e) in self.history.iter_mut().zip(&mut self.geometry).zip(people) {
            if let Some(e) = e {
                let first = h.count == 0;
                if h.push(e) {
                    self.seen += usize::from(first);
                    g.valid = false;
                }
            }
        }
        if self.history.is_empty() {
            return (cmd, None);
        }
        if self.seen < self.history.len() {
            self.holding_ticks += 1;
            return (PlanarTwist::STOP, None);
        }
        if pose.heading_rad.to_bits() != self.heading_rad.to_bits() {
            self.heading_rad = pose.heading_rad;
            self.direction = direction.unwrap_or_else(|| pose.direction());
        }
        let heading = self.direction;
        let several = self.history.len() > 1;
        // The person with the smallest margin to the protective distance;
        // a person whose reading went stale is the most critical of all.
        let mut critical = (f64::INFINITY, 0usize, 0.0f64, 0.0f64, 0.0f64);
        for (i, (h, g)) in self.history.iter().zip(&mut self.geometry).enumerate() {
            if !g.holds_at(&pose.position) {
                let to_person = h.newest.position - pose.position;
                let d = to_person.norm();
                let toward = (d > 1e-9).then(|| to_person / d);
                // The speed towards the base: along −toward, i.e. the
                // negated component along toward (bitwise the same).
                let approach_m_s = match (h.velocity, toward) {
                    (Some(v), Some(u)) => (-v.dot(&u)).max(0.0),
                    _ => 0.0,
                };
                *g = PersonGeometry {
                    valid: true,
                    base: pose.position,
                    separation_m: d - self.base_radius_m - self.person_radii_m[i],
                    toward,
                    approach_m_s,
                };
            }
            let separation = g.separation_m;
            let closing = match g.toward {
                Some(u) => cmd.v_m_s * heading.dot(&u),
                None => 0.0,
            };
            let v_h = g.approach_m_s;
            let stale = people.get(i).is_none_or(Option::is_none);
            let margin = if stale {
                f64::NEG_INFINITY
            } else if several {
                let ssm = &self.base_ssm;
                separation - protective_separation(ssm, ssm.human_speed_m_s(v_h, false), closing).protective_m
            } else {
                separation
            };
            if margin < critical.0 || i == 0 {
                critical = (margin, i, separation, closing, v_h);
            }
        }
        let (_, i, separation, closing, v_h) = critical;
        let sampled = match people.get(i).copied().flatten() {
            Some(e) => e.sampled_at_s,
            // Stale: the supervisor sees the age of the last reading.
            None => self.history[i].newest.sampled_at_s,
        };
        if !self.consult_every_tick && !self.supervisor.in_protective_stop() {
            let age = now_s - sampled;
            let fresh = age >= 0.0 && age <= self.max_operator_age_s;
            let finite = [now_s, separation, closing, v_h, cmd.v_m_s, cmd.omega_rad_s].iter().all(|v| v.is_finite());
            if fresh && finite {
                let ssm = &self.base_ssm;
                let clear = closing <= self.approach_tolerance_m_s
                    || protective_separation(ssm, ssm.human_speed_m_s(v_h, false), closing).protective_m
                        < separation - 1e-6;
                if clear {
                    self.fast_passes += 1;
                    return (cmd, Some((Verdict::Pass, StopReason::None)));
                }
            }
        }
        let mut base_cmd = PlanarTwist { v_m_s: cmd.v_m_s, omega_rad_s: cmd.omega_rad_s };
        let d = self.supervisor.check_base(now_s, sampled, separation, closing, v_h, false, &mut base_cmd);
        let out = match (d.verdict, d.reason) {
            (Verdict::Pass, _) => cmd,
            // Slowed down along the same path (v and ω scaled alike).
            (Verdict::Limited, _) => PlanarTwist { v_m_s: base_cmd.v_m_s, omega_rad_s: base_cmd.omega_rad_s },
            // Stopped for separation: no translation, the turn is kept.
            (Verdict::ProtectiveStop, StopReason::Separation) => {
                PlanarTwist { v_m_s: 0.0, omega_rad_s: cmd.omega_rad_s }
            }
            _ => PlanarTwist::STOP,
        };
        (out, Some((d.verdict, d.reason)))
    }
}
