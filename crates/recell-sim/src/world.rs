//! The base world: a fixed-step, seeded simulation of one base, its
//! controller, static obstacles, workbenches and walking people, observed
//! through sensor models; and the run's metrics.
//!
//! One tick at `t = k/rate`: people move to their positions at `t`; the pose
//! and people sensors sample the truth and deliver what their latency allows;
//! the controller steps on the newest readings (a missing or stale reading
//! stops the base); the base applies the command within its limits; the
//! metrics are updated from the truth.

use std::path::Path;

use nalgebra::Point2;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use recell_nav::analysis::{critical_strength, gamma_for_gradient_fraction};
use recell_nav::control::{PersonAttractor, Sense, WorkbenchParams, wrap_angle};
use recell_nav::{
    Field, Goal, GradientTracker, LocalAttractor, PersonAvoidance, PersonEstimate, PlanarTwist, Pose2, Repulsor,
    TableField, Workbench,
};
use serde::Serialize;

use crate::base::{Base, BaseModel, HeadingTrig};
use crate::people::Walker;
use crate::safety::BaseGuard;
use crate::scenario::{Scenario, ScenarioError, point};
use crate::sensor::{Noisy, Sensor, SensorSpec};

impl Noisy for Pose2 {
    fn with_noise<R: rand::Rng + ?Sized>(&self, s: f64, a: f64, rng: &mut R) -> Self {
        Pose2 { position: self.position.with_noise(s, a, rng), heading_rad: self.heading_rad.with_noise(a, 0.0, rng) }
    }
}

/// The controller of a run.
#[derive(Debug, Clone)]
pub enum Controller {
    /// Gradient tracking (eq. 4.17–4.19).
    Gradient(GradientTracker),
    /// Among walking people (section 5.4.1).
    Person(PersonAvoidance),
    /// Around a workbench (section 5.3.1).
    Workbench(Workbench),
}

impl Controller {
    /// The field as the controller sees it now.
    pub fn field(&self) -> &Field {
        match self {
            Controller::Gradient(c) => &c.field,
            Controller::Person(c) => c.field(),
            Controller::Workbench(c) => &c.tracker.field,
        }
    }

    fn field_mut(&mut self) -> &mut Field {
        match self {
            Controller::Gradient(c) => &mut c.field,
            Controller::Person(c) => c.field_mut(),
            Controller::Workbench(c) => &mut c.tracker.field,
        }
    }

    fn reached(&self) -> bool {
        match self {
            Controller::Gradient(c) => c.reached(),
            Controller::Person(c) => c.reached(),
            Controller::Workbench(c) => c.reached(),
        }
    }
}

/// Decay of a Gaussian: γ itself, or the one with 30 % of the peak gradient
/// at the field radius.
fn decay(gamma: Option<f64>, field_radius_m: Option<f64>) -> f64 {
    match (gamma, field_radius_m) {
        (Some(g), _) => g,
        (None, Some(r)) => gamma_for_gradient_fraction(r, 0.3).unwrap_or(1.0),
        (None, None) => 1.0,
    }
}

/// The static field of a scenario (goal, obstacles, attractors, tables).
pub fn static_field(s: &Scenario) -> Field {
    let goal = Goal { position: point(&s.goal.position), sigma: s.goal.sigma };
    let mut field = Field::new(goal);
    for o in &s.obstacles {
        field.repulsors.push(Repulsor {
            center: point(&o.center),
            beta: o.beta,
            gamma: decay(o.gamma, o.field_radius_m),
        });
    }
    for a in &s.attractors {
        let center = s.attractor_position(a);
        let alpha = match (a.alpha, a.strength_ratio) {
            (Some(al), _) => al,
            (None, Some(r)) => match critical_strength(&goal, &center, a.gamma) {
                Ok(c) if c.alpha_tilde.is_finite() => r * c.alpha_tilde,
                _ => 0.0,
            },
            (None, None) => 0.0,
        };
        field.attractors.push(LocalAttractor { center, alpha, gamma: a.gamma });
    }
    for t in &s.tables {
        field.tables.push(TableField {
            center: point(&t.center),
            heading_rad: t.heading_deg.to_radians(),
            half_size: nalgebra::Vector2::new(t.field_size_m[0] / 2.0, t.field_size_m[1] / 2.0),
            k: t.k,
            gamma: t.gamma,
        });
    }
    field
}

/// Options of one run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Seed of every random draw of the run.
    pub seed: u64,
    /// Keep the trajectory (off in sweeps).
    pub record: bool,
}

/// One recorded tick.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t_s: f64,
    /// True base pose.
    pub x_m: f64,
    /// True base pose.
    pub y_m: f64,
    /// True heading, rad.
    pub heading_rad: f64,
    /// Applied linear velocity, m/s.
    pub v_m_s: f64,
    /// Applied angular velocity, rad/s.
    pub omega_rad_s: f64,
    /// Centre distance to the nearest person, m (NaN without people).
    pub person_distance_m: f64,
    /// Smallest footprint clearance to any obstacle, person or table, m.
    pub clearance_m: f64,
    /// People's true positions.
    pub people: Vec<(f64, f64)>,
    /// Local attractors' positions as the controller placed them.
    pub attractors: Vec<(f64, f64)>,
}

/// On which side the base went around something.
#[derive(Debug, Clone, Serialize)]
pub struct Passed {
    /// Obstacle, person or table name.
    pub obstacle: String,
    /// `"left"`: the obstacle stayed on the base's right; `"right"`: on its
    /// left; `"none"` when the base did not go past it (|swept| < 90°).
    pub side: &'static str,
    /// Angle swept by the base-to-obstacle direction, degrees (negative:
    /// clockwise, the obstacle on the base's right).
    pub swept_deg: f64,
}

/// Closest approach to one obstacle, person or table.
#[derive(Debug, Clone, Serialize)]
pub struct Approach {
    /// Name.
    pub name: String,
    /// `"obstacle"`, `"person"` or `"table"`.
    pub kind: &'static str,
    /// Smallest distance from the base centre to the obstacle's centre (for a
    /// table: to its rectangle), m.
    pub min_distance_m: f64,
    /// The distance below which the footprints overlap (radii summed), m.
    pub safety_distance_m: f64,
    /// `min_distance_m − safety_distance_m`, m.
    pub min_clearance_m: f64,
    /// When the minimum happened, s.
    pub at_s: f64,
}

/// The metrics of one run.
#[derive(Debug, Clone, Serialize)]
pub struct RunMetrics {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Whether the goal (and, for the workbench, its heading) was reached.
    pub reached_goal: bool,
    /// When, s (None if not).
    pub time_to_goal_s: Option<f64>,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Length of the base's path, m.
    pub path_length_m: f64,
    /// Smallest gap between the base footprint and any obstacle, person or
    /// table surface, m (negative: overlap).
    pub min_clearance_m: f64,
    /// The base's footprint radius, m: clearance is measured from it.
    pub safety_radius_m: f64,
    /// Whether any footprint overlapped (min clearance < 0).
    pub clearance_violated: bool,
    /// Side of each obstacle, person and table.
    pub passed: Vec<Passed>,
    /// Closest approach to each.
    pub approaches: Vec<Approach>,
    /// Largest |ω| applied, rad/s.
    pub max_abs_omega_rad_s: f64,
    /// Largest |v| applied, m/s.
    pub max_abs_v_m_s: f64,
    /// Total heading change ∫|ω| dt, rad.
    pub heading_change_rad: f64,
    /// Sign reversals of ω with |ω| > 0.2 rad/s (sway).
    pub omega_reversals: u32,
    /// Episodes of at least 0.5 s stopped short of the goal.
    pub stalls: u32,
    /// Ticks with a missing or stale reading.
    pub stale_ticks: u64,
    /// Distance from the goal at the end, m.
    pub final_goal_distance_m: f64,
    /// Final true pose.
    pub final_pose: Pose2,
    /// Workbench: circumnavigation sense chosen.
    pub sense: Option<Sense>,
    /// Workbench: ticks in which the local-minimum escape steered.
    pub escape_ticks: Option<u64>,
    /// Whether the base's commands went through the SSM supervisor.
    pub supervisor_enabled: bool,
    /// Protective stops: entries into the stopped state (0 without the supervisor).
    pub protective_stops: usize,
    /// Ticks the supervisor held the base stopped.
    pub supervisor_stop_ticks: usize,
    /// Ticks the supervisor slowed the base down.
    pub supervisor_limited_ticks: usize,
    /// Whether the footprint overlapped something while the base was
    /// moving towards it (faster than 0.01 m/s): the contact speed and
    /// separation monitoring must prevent. A person walking into a base that
    /// stands or drives away is a clearance violation but not this.
    pub contact_while_approaching: bool,
    /// Largest speed of the base towards what it touched, during a contact,
    /// m/s (0 without contact).
    pub max_contact_approach_m_s: f64,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Metrics.
    pub metrics: RunMetrics,
    /// Trajectory (empty unless recorded).
    pub samples: Vec<Sample>,
    /// The field at the start (for plots).
    pub field_at_start: Field,
    /// The field at the closest approach to a person (for plots).
    pub field_at_closest: Field,
}

/// Closest approach and swept angle of one obstacle, person or table.
///
/// The swept angle is the sum over ticks of the wrapped change of the
/// direction from the base to the obstacle. It telescopes to the last angle
/// minus the first plus 2π per net wrap-around, so `atan2` is only needed for
/// the first and last directions and on the ticks where the direction
/// changes half-plane (crossing the x axis) or flips (collinear opposite),
/// where the wrapped change is computed exactly as a per-tick sum would.
struct Tracked {
    name: String,
    kind: &'static str,
    safety: f64,
    min: f64,
    at: f64,
    first_angle: Option<f64>,
    last: nalgebra::Vector2<f64>,
    wraps: f64,
}

impl Tracked {
    fn new(name: &str, kind: &'static str, safety: f64) -> Self {
        Self {
            name: name.into(),
            kind,
            safety,
            min: f64::INFINITY,
            at: 0.0,
            first_angle: None,
            last: nalgebra::Vector2::zeros(),
            wraps: 0.0,
        }
    }

    fn observe(&mut self, t: f64, distance: f64, from_base: nalgebra::Vector2<f64>) {
        if distance < self.min {
            self.min = distance;
            self.at = t;
        }
        if self.first_angle.is_none() {
            self.first_angle = Some(from_base.y.atan2(from_base.x));
        } else {
            let last = self.last;
            let half_plane_changed = last.y.is_sign_negative() != from_base.y.is_sign_negative();
            let cross = last.x * from_base.y - last.y * from_base.x;
            if half_plane_changed || (cross == 0.0 && last.dot(&from_base) <= 0.0) {
                let (a0, a1) = (last.y.atan2(last.x), from_base.y.atan2(from_base.x));
                let raw = a1 - a0;
                self.wraps += ((wrap_angle(raw) - raw) / std::f64::consts::TAU).round();
            }
        }
        self.last = from_base;
    }

    /// Angle swept by the direction from the base, rad.
    fn swept(&self) -> f64 {
        match self.first_angle {
            Some(first) => self.last.y.atan2(self.last.x) - first + std::f64::consts::TAU * self.wraps,
            None => 0.0,
        }
    }
}

/// A prepared run: the scenario turned into a world.
pub struct World {
    scenario: Scenario,
    base: Base,
    controller: Controller,
    walkers: Vec<Walker>,
    first_person_repulsor: usize,
    pose_sensor: Sensor<Pose2>,
    people_sensors: Vec<Sensor<Point2<f64>>>,
    estimates: Vec<Option<PersonEstimate>>,
    dt: f64,
    heading_trig: HeadingTrig,
    guard: Option<BaseGuard>,
}

impl World {
    /// Builds the world of `scenario`; replay files are read relative to `dir`.
    pub fn new(scenario: Scenario, dir: Option<&Path>) -> Result<Self, ScenarioError> {
        let s = &scenario;
        let model = BaseModel::by_name(&s.robot.model).ok_or_else(|| ScenarioError::Invalid {
            source_name: s.name.clone(),
            field: "robot.model".into(),
            message: format!("unknown base `{}`", s.robot.model),
        })?;
        let start = Pose2::new(s.robot.start[0], s.robot.start[1], s.robot.heading_deg.to_radians());
        let mut field = static_field(s);
        let tracker = s.controller.tracker();
        let mut walkers = Vec::new();
        for (i, p) in s.people.iter().enumerate() {
            walkers.push(Walker::from_spec(&p.walk, dir, &format!("people[{i}].walk"))?);
        }
        let first_person_repulsor = field.repulsors.len();
        let controller = match s.controller.kind.as_str() {
            "person" => {
                let template =
                    s.people.first().map_or(Repulsor { center: Point2::origin(), beta: 1.0, gamma: 1.0 }, |p| {
                        Repulsor { center: Point2::origin(), beta: p.beta, gamma: decay(p.gamma, p.field_radius_m) }
                    });
                let attractor = s.people.first().and_then(|p| p.attractor.as_ref()).map(|a| PersonAttractor {
                    angle_rad: a.angle_deg.to_radians(),
                    distance_m: a.distance_m,
                    radius_m: a.radius_m,
                    strength_ratio: a.strength_ratio,
                });
                let mut c =
                    PersonAvoidance::new(tracker, field, s.people.len(), template, attractor, s.controller.predictive);
                c.prediction = s.controller.prediction;
                Controller::Person(c)
            }
            kind => {
                // People get a repulsor each, moved to their measured position.
                for p in &s.people {
                    field.repulsors.push(Repulsor {
                        center: Point2::origin(),
                        beta: 0.0,
                        gamma: decay(p.gamma, p.field_radius_m),
                    });
                }
                if kind == "workbench" {
                    let params = WorkbenchParams {
                        goal_heading_rad: s.goal.heading_deg.map(f64::to_radians),
                        align_speed: s.controller.align_speed,
                        ..WorkbenchParams::default()
                    };
                    Controller::Workbench(Workbench::new(tracker, field, params))
                } else {
                    Controller::Gradient(GradientTracker::new(tracker, field))
                }
            }
        };
        let sensor_err = |e: crate::sensor::SensorError| ScenarioError::Invalid {
            source_name: s.name.clone(),
            field: "sensors".into(),
            message: e.to_string(),
        };
        let pose_spec = s.sensors.pose.unwrap_or(SensorSpec::ideal(s.rate_hz));
        let people_spec = s.sensors.people.unwrap_or(SensorSpec::ideal(s.rate_hz));
        let pose_sensor = Sensor::new(pose_spec).map_err(sensor_err)?;
        let guard = if s.supervisor.enabled {
            let params = s.supervisor.params(s.rate_hz, &people_spec, &pose_spec, &model);
            Some(BaseGuard::new(params, model.radius_m, s.people.iter().map(|p| p.radius_m).collect(), &s.name)?)
        } else {
            None
        };
        let mut people_sensors = Vec::new();
        for _ in &s.people {
            people_sensors.push(Sensor::new(people_spec).map_err(sensor_err)?);
        }
        Ok(Self {
            estimates: vec![None; s.people.len()],
            dt: 1.0 / s.rate_hz,
            base: Base::new(model, start),
            controller,
            walkers,
            first_person_repulsor,
            pose_sensor,
            people_sensors,
            scenario,
            heading_trig: HeadingTrig::default(),
            guard,
        })
    }

    /// The field the controller would follow at time `t` with perfect
    /// knowledge of the people (for `recell field` and plots).
    pub fn field_at(&mut self, t: f64) -> Field {
        let first = self.first_person_repulsor;
        for (i, w) in self.walkers.iter().enumerate() {
            let p = w.position(t);
            let ahead = w.position(t + 0.5) - p;
            let heading = if ahead.norm() > 1e-6 { Some(ahead.normalize()) } else { None };
            match &mut self.controller {
                Controller::Person(c) => c.set_person(i, &p, heading.as_ref()),
                other => {
                    let rep = &mut other.field_mut().repulsors[first + i];
                    rep.center = p;
                    rep.beta = self.scenario.people[i].beta;
                }
            }
        }
        self.controller.field().clone()
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The base model.
    pub fn base_model(&self) -> &BaseModel {
        &self.base.model
    }

    /// Runs to the goal or the duration.
    pub fn run(mut self, options: RunOptions) -> RunResult {
        // Xoshiro256++: the sensors draw two or three normals per reading, and
        // ChaCha8's block refills were a tenth of the sensors' cost.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
        let s = &self.scenario;
        let robot_r = self.base.model.radius_m;
        let mut tracked: Vec<Tracked> = Vec::new();
        for o in &s.obstacles {
            tracked.push(Tracked::new(&o.name, "obstacle", o.radius_m + robot_r));
        }
        for p in &s.people {
            tracked.push(Tracked::new(&p.name, "person", p.radius_m + robot_r));
        }
        for t in &s.tables {
            tracked.push(Tracked::new(&t.name, "table", robot_r));
        }
        let tables: Vec<TableField> = s
            .tables
            .iter()
            .map(|t| TableField {
                center: point(&t.center),
                heading_rad: t.heading_deg.to_radians(),
                half_size: nalgebra::Vector2::new(t.size_m[0] / 2.0, t.size_m[1] / 2.0),
                k: 1.0,
                gamma: 1.0,
            })
            .collect();
        let obstacles: Vec<Point2<f64>> = s.obstacles.iter().map(|o| point(&o.center)).collect();
        let goal = point(&s.goal.position);
        let steps = (s.duration_s * s.rate_hz).round() as u64;
        let mut samples = Vec::new();
        let mut people_now: Vec<Point2<f64>> = vec![Point2::origin(); self.walkers.len()];
        let field_at_start = self.controller.field().clone();
        let mut field_at_closest = field_at_start.clone();
        let mut closest_person = f64::INFINITY;
        let (mut path, mut max_w, mut max_v, mut heading_change) = (0.0, 0.0f64, 0.0f64, 0.0);
        let (mut reversals, mut stalls, mut stale_ticks, mut stopped_ticks) = (0u32, 0u32, 0u64, 0u64);
        let mut last_sign = 0.0f64;
        let mut min_clearance = f64::INFINITY;
        let mut time_to_goal = None;
        let mut max_contact_approach = 0.0f64;
        let mut t = 0.0;
        for k in 0..=steps {
            t = k as f64 * self.dt;
            for (i, w) in self.walkers.iter().enumerate() {
                people_now[i] = w.position(t);
                self.people_sensors[i].update(t, &people_now[i], &mut rng);
                self.estimates[i] = self.people_sensors[i]
                    .latest(t)
                    .map(|r| PersonEstimate { position: r.value, sampled_at_s: r.sampled_at_s });
            }
            self.pose_sensor.update(t, &self.base.pose, &mut rng);
            let pose = self.pose_sensor.latest(t).map(|r| r.value);

            // Metrics of the true state at t.
            let x = self.base.pose.position;
            let mut nearest_person = f64::NAN;
            let mut tick_clearance = f64::INFINITY;
            // `tracked` holds the obstacles, then the people, then the tables.
            let (tracked_obstacles, rest) = tracked.split_at_mut(obstacles.len());
            let (tracked_people, tracked_tables) = rest.split_at_mut(people_now.len());
            for (tr, o) in tracked_obstacles.iter_mut().zip(&obstacles) {
                let rel = o - x;
                let d = rel.norm();
                tr.observe(t, d, rel);
                tick_clearance = tick_clearance.min(d - tr.safety);
            }
            for (tr, p) in tracked_people.iter_mut().zip(&people_now) {
                let rel = p - x;
                let d = rel.norm();
                // NaN (no person yet) is replaced by the first distance.
                if nearest_person.is_nan() || d < nearest_person {
                    nearest_person = d;
                }
                tr.observe(t, d, rel);
                tick_clearance = tick_clearance.min(d - tr.safety);
            }
            for (tr, tb) in tracked_tables.iter_mut().zip(&tables) {
                let d = tb.signed_distance(&x);
                tr.observe(t, d, tb.center - x);
                tick_clearance = tick_clearance.min(d - tr.safety);
            }
            min_clearance = f64::min(min_clearance, tick_clearance);
            if tick_clearance < 0.0 {
                // The base's speed towards each thing it overlaps: the rate
                // of change of the distance along the true motion.
                let step = self.base.pose.direction() * (self.base.v * 1e-6);
                let ahead = x + step;
                for (j, tr) in tracked.iter().enumerate() {
                    let (now, then) = if j < obstacles.len() {
                        ((obstacles[j] - x).norm(), (obstacles[j] - ahead).norm())
                    } else if j < obstacles.len() + people_now.len() {
                        let p = people_now[j - obstacles.len()];
                        ((p - x).norm(), (p - ahead).norm())
                    } else {
                        let tb = &tables[j - obstacles.len() - people_now.len()];
                        (tb.signed_distance(&x), tb.signed_distance(&ahead))
                    };
                    if now < tr.safety {
                        max_contact_approach = max_contact_approach.max((now - then) / 1e-6);
                    }
                }
            }
            if nearest_person < closest_person {
                closest_person = nearest_person;
                if options.record {
                    field_at_closest.clone_from(self.controller.field());
                }
            }
            if options.record {
                samples.push(Sample {
                    t_s: t,
                    x_m: x.x,
                    y_m: x.y,
                    heading_rad: self.base.pose.heading_rad,
                    v_m_s: self.base.v,
                    omega_rad_s: self.base.omega,
                    person_distance_m: nearest_person,
                    clearance_m: tick_clearance,
                    people: people_now.iter().map(|p| (p.x, p.y)).collect(),
                    attractors: self
                        .controller
                        .field()
                        .attractors
                        .iter()
                        .filter(|a| a.alpha > 0.0)
                        .map(|a| (a.center.x, a.center.y))
                        .collect(),
                });
            }
            if self.controller.reached() {
                time_to_goal = Some(t);
                break;
            }
            if k == steps {
                break;
            }

            // Control.
            let stale_person = self.estimates.iter().any(Option::is_none) && k > 0;
            let cmd = match &mut self.controller {
                Controller::Person(c) => c.step_at(t, pose.as_ref(), &self.estimates, self.dt),
                other => {
                    let mut stop = false;
                    let first = self.first_person_repulsor;
                    let field = other.field_mut();
                    for (i, e) in self.estimates.iter().enumerate() {
                        let rep = &mut field.repulsors[first + i];
                        match e {
                            Some(e) => {
                                rep.center = e.position;
                                rep.beta = s.people[i].beta;
                            }
                            None => stop |= rep.beta > 0.0,
                        }
                    }
                    let pose = if stop { None } else { pose.as_ref() };
                    match other {
                        Controller::Gradient(c) => c.step(pose, self.dt),
                        Controller::Workbench(c) => c.step(pose, self.dt),
                        Controller::Person(_) => PlanarTwist::STOP,
                    }
                }
            };
            // The supervisor between the controller and the wheels.
            let cmd = match &mut self.guard {
                Some(g) => {
                    // The person controller holds the heading's unit vector.
                    let direction = match (&self.controller, &pose) {
                        (Controller::Person(c), Some(p)) => c.heading_direction(p.heading_rad),
                        _ => None,
                    };
                    g.guard_with_direction(t, pose.as_ref(), direction, &self.estimates, cmd).0
                }
                None => cmd,
            };
            if pose.is_none() || stale_person {
                stale_ticks += 1;
            }
            let before = self.base.pose.position;
            self.base.step_with(&cmd, self.dt, &mut self.heading_trig);
            path += (self.base.pose.position - before).norm();
            max_w = max_w.max(self.base.omega.abs());
            max_v = max_v.max(self.base.v.abs());
            heading_change += self.base.omega.abs() * self.dt;
            if self.base.omega.abs() > 0.2 {
                let sign = self.base.omega.signum();
                if last_sign != 0.0 && sign != last_sign {
                    reversals += 1;
                }
                last_sign = sign;
            }
            if cmd.v_m_s == 0.0 && cmd.omega_rad_s.abs() < 1e-3 && !self.controller.reached() {
                stopped_ticks += 1;
                if stopped_ticks as f64 * self.dt >= 0.5 && (stopped_ticks - 1) as f64 * self.dt < 0.5 {
                    stalls += 1;
                }
            } else {
                stopped_ticks = 0;
            }
        }
        let passed = tracked
            .iter()
            .map(|tr| {
                let swept = tr.swept();
                Passed {
                    obstacle: tr.name.clone(),
                    side: if swept.abs() < std::f64::consts::FRAC_PI_2 {
                        "none"
                    } else if swept < 0.0 {
                        "left"
                    } else {
                        "right"
                    },
                    swept_deg: swept.to_degrees(),
                }
            })
            .collect();
        let approaches = tracked
            .iter()
            .map(|tr| Approach {
                name: tr.name.clone(),
                kind: tr.kind,
                min_distance_m: tr.min,
                safety_distance_m: tr.safety,
                min_clearance_m: tr.min - tr.safety,
                at_s: tr.at,
            })
            .collect();
        let (sense, escape_ticks) = match &self.controller {
            Controller::Workbench(c) => (c.sense(), Some(c.escape_ticks())),
            _ => (None, None),
        };
        RunResult {
            metrics: RunMetrics {
                scenario: s.name.clone(),
                seed: options.seed,
                reached_goal: time_to_goal.is_some(),
                time_to_goal_s: time_to_goal,
                duration_s: t,
                path_length_m: path,
                min_clearance_m: min_clearance,
                safety_radius_m: robot_r,
                clearance_violated: min_clearance < 0.0,
                passed,
                approaches,
                max_abs_omega_rad_s: max_w,
                max_abs_v_m_s: max_v,
                heading_change_rad: heading_change,
                omega_reversals: reversals,
                stalls,
                stale_ticks,
                final_goal_distance_m: (goal - self.base.pose.position).norm(),
                final_pose: self.base.pose,
                sense,
                escape_ticks,
                supervisor_enabled: self.guard.is_some(),
                protective_stops: self.guard.as_ref().map_or(0, |g| g.supervisor().protective_stops()),
                supervisor_stop_ticks: self.guard.as_ref().map_or(0, |g| g.supervisor().stop_ticks()),
                supervisor_limited_ticks: self.guard.as_ref().map_or(0, |g| g.supervisor().limited_ticks()),
                contact_while_approaching: max_contact_approach > 0.01,
                max_contact_approach_m_s: max_contact_approach,
            },
            samples,
            field_at_start,
            field_at_closest,
        }
    }
}

/// Loads nothing: runs an already validated scenario.
pub fn run(scenario: Scenario, dir: Option<&Path>, options: RunOptions) -> Result<RunResult, ScenarioError> {
    Ok(World::new(scenario, dir)?.run(options))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;

    /// The telescoped swept angle equals the per-tick sum of wrapped changes
    /// (the definition), for paths that circle the obstacle several times
    /// either way, cross the negative x axis, sit exactly on it, and jump by
    /// half a turn.
    #[test]
    fn swept_angle_is_the_sum_of_wrapped_changes() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for case in 0..50 {
            let mut tr = Tracked::new("o", "obstacle", 0.0);
            let mut naive = 0.0;
            let mut last: Option<f64> = None;
            let mut angle: f64 = rng.random_range(-3.0..3.0);
            let rate = rng.random_range(-0.3..0.3);
            for k in 0..2000 {
                angle += rate + rng.random_range(-0.2..0.2);
                let r = 1.0 + 0.5 * (k as f64 * 0.01).sin();
                let mut v = Vector2::new(r * angle.cos(), r * angle.sin());
                if case % 5 == 0 && k % 97 == 0 {
                    v = Vector2::new(-r, if k % 2 == 0 { 0.0 } else { -0.0 });
                }
                if case % 7 == 0 && k % 89 == 0 {
                    v = -tr.last;
                }
                let a = v.y.atan2(v.x);
                if let Some(l) = last {
                    naive += wrap_angle(a - l);
                }
                last = Some(a);
                tr.observe(k as f64, r, v);
            }
            assert!((tr.swept() - naive).abs() < 1e-9, "case {case}: {} vs {naive}", tr.swept());
        }
        assert_eq!(Tracked::new("o", "obstacle", 0.0).swept(), 0.0);
    }
}
