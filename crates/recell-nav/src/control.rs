//! Gradient-tracking controllers of a unicycle base (differential drive).
//!
//! - [`GradientTracker`] (eq. 4.17–4.19): heading along `−∇U`,
//!   `ω = K φ`, `v = min(a₀t, v₀, √(2a₀d))`, both saturated.
//! - [`PersonAvoidance`] (section 5.4.1): the same with a repulsor and a local
//!   attractor travelling with each person, `R_a = min(R_a, d_local-global)`
//!   (eq. 5.26), α = ratio · α̃ recomputed every tick, and the predictive
//!   speed limit of eq. 5.27–5.28 (as corrected in docs/errata.md,
//!   "Predictive speed limit of the base").
//! - [`Workbench`] (section 5.3.1): direction `λ_d = −∇U/‖∇U‖` (eq. 5.22),
//!   circumnavigation sense by the shorter arc around the table, escape from
//!   local minima along the tangent versor (eq. 5.23–5.25), and a final turn
//!   to the goal heading.
//!
//! Every controller is built once and then stepped with
//! `step(&mut self, input, dt)`; steps allocate nothing and perform no I/O.
//! A missing or stale pose (`None`) makes the base stop.

use std::f64::consts::PI;

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

pub use recell_core::planar::{PlanarTwist, Pose2, wrap_angle};

use crate::analysis::{critical_strength_near, gamma_for_gradient_fraction};
use crate::field::{Field, LocalAttractor, Repulsor};

/// Parameters of gradient tracking (eq. 4.17–4.19).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerParams {
    /// Heading gain K, 1/s.
    pub gain: f64,
    /// Acceleration a₀ of the speed profile, m/s².
    pub accel_m_s2: f64,
    /// Maximum linear speed v₀, m/s.
    pub v_max_m_s: f64,
    /// Maximum angular speed, rad/s.
    pub omega_max_rad_s: f64,
    /// The goal counts as reached within this distance, m.
    pub goal_tolerance_m: f64,
}

impl TrackerParams {
    /// Section 4.4.2: K = 5, a₀ = 0.15 m/s², v₀ = 0.1 m/s, Turtlebot3 ω limit
    /// 2.84 rad/s (Table 4.4), 2 cm goal tolerance.
    pub fn turtlebot() -> Self {
        Self { gain: 5.0, accel_m_s2: 0.15, v_max_m_s: 0.1, omega_max_rad_s: 2.84, goal_tolerance_m: 0.02 }
    }

    /// Whether every parameter is a positive finite number.
    pub fn is_valid(&self) -> bool {
        [self.gain, self.accel_m_s2, self.v_max_m_s, self.omega_max_rad_s, self.goal_tolerance_m]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0)
    }
}

/// Gradient tracking of a static field (eq. 4.17–4.19).
#[derive(Debug, Clone)]
pub struct GradientTracker {
    /// Parameters.
    pub params: TrackerParams,
    /// The field followed.
    pub field: Field,
    /// Time since the motion (re)started, for the `a₀t` ramp, s.
    elapsed_s: f64,
    reached: bool,
}

impl GradientTracker {
    /// A tracker of `field`.
    pub fn new(params: TrackerParams, field: Field) -> Self {
        Self { params, field, elapsed_s: 0.0, reached: false }
    }

    /// Whether the goal was reached.
    pub fn reached(&self) -> bool {
        self.reached
    }

    /// The command along the direction `desired` (not necessarily unit),
    /// with the speed profile of eq. 4.19 capped at `v_cap`.
    fn track(&mut self, pose: &Pose2, desired: &Vector2<f64>, v_cap: f64, dt: f64) -> PlanarTwist {
        self.track_toward(pose, desired, || desired.y.atan2(desired.x), v_cap, dt)
    }

    /// [`Self::track`] with the direction angle of `desired` supplied by
    /// `desired_angle` (called at most once, when the base moves), so that a
    /// caller that keeps it from an earlier tick need not recompute it.
    fn track_toward(
        &mut self,
        pose: &Pose2,
        desired: &Vector2<f64>,
        desired_angle: impl FnOnce() -> f64,
        v_cap: f64,
        dt: f64,
    ) -> PlanarTwist {
        let p = &self.params;
        // Squared distances: the square roots are taken only where needed.
        let d2 = (self.field.goal.position - pose.position).norm_squared();
        if d2 <= p.goal_tolerance_m * p.goal_tolerance_m {
            self.reached = true;
            return PlanarTwist::STOP;
        }
        if !desired.x.is_finite() || !desired.y.is_finite() || desired.norm_squared() <= 1e-24 {
            return PlanarTwist::STOP;
        }
        self.elapsed_s += dt;
        let phi = wrap_angle(desired_angle() - pose.heading_rad);
        let omega = (p.gain * phi).clamp(-p.omega_max_rad_s, p.omega_max_rad_s);
        let v = (p.accel_m_s2 * self.elapsed_s).min(p.v_max_m_s).min(v_cap).max(0.0);
        // The braking limit √(2 a₀ d) binds where v⁴ > (2 a₀)² d².
        let two_a = 2.0 * p.accel_m_s2;
        let v = if v * v * (v * v) > two_a * two_a * d2 { (two_a * d2.sqrt()).sqrt() } else { v };
        PlanarTwist { v_m_s: v, omega_rad_s: omega }
    }

    /// One control tick: `pose` is the newest estimate (None when stale).
    pub fn step(&mut self, pose: Option<&Pose2>, dt: f64) -> PlanarTwist {
        let Some(pose) = pose else {
            self.elapsed_s = 0.0;
            return PlanarTwist::STOP;
        };
        let desired = -self.field.gradient(&pose.position);
        self.track(pose, &desired, f64::INFINITY, dt)
    }
}

/// The predictive speed limit of section 5.4.1 (eq. 5.27–5.28, corrected):
/// the base is moved ahead `v N/f` along its heading, the field direction there
/// is compared with the one here, and the speed is
/// `v_max / (1 + exp((2|ε|/ρ_T − 1) α_T))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictiveLimit {
    /// Look-ahead N, samples.
    pub horizon_samples: u32,
    /// Control rate f, Hz (the horizon is N/f seconds).
    pub rate_hz: f64,
    /// Steepness α_T.
    pub alpha_t: f64,
    /// Heading error ρ_T at which the speed is halved... at ε = ρ_T/2, rad.
    pub rho_t_rad: f64,
}

impl PredictiveLimit {
    /// Section 5.4.1: N = 30 at 60 Hz, α_T = 3, ρ_T = π/4.
    pub fn tiago() -> Self {
        Self { horizon_samples: 30, rate_hz: 60.0, alpha_t: 3.0, rho_t_rad: PI / 4.0 }
    }

    /// The horizon N/f, s.
    pub fn horizon_s(&self) -> f64 {
        self.horizon_samples as f64 / self.rate_hz
    }

    /// The speed factor (in (0, 1)) for a heading error `epsilon_rad`.
    pub fn factor(&self, epsilon_rad: f64) -> f64 {
        self.capped(1.0, epsilon_rad)
    }

    /// `v_max ·` [`Self::factor`]: the exponent's scale `2α_T/ρ_T` does not
    /// wait for ε (the division runs beside the heading error's `atan2`),
    /// and `v_max` is divided by the denominator directly; each tick's speed
    /// limit waits for the one before it through the look-ahead distance.
    #[inline]
    pub fn capped(&self, v_max: f64, epsilon_rad: f64) -> f64 {
        let scale = 2.0 * self.alpha_t / self.rho_t_rad;
        v_max / (1.0 + (epsilon_rad.abs() * scale - self.alpha_t).exp())
    }

    /// The heading error between `here` (`−∇U` at the pose) and `−∇U` at
    /// the predicted point.
    pub fn heading_error(&self, field: &Field, pose: &Pose2, v: f64, here: &Vector2<f64>) -> f64 {
        self.heading_error_along(field, pose, &pose.direction(), v, here)
    }

    /// [`Self::heading_error`] with the heading's unit vector `direction`
    /// given (the same value as `pose.direction()`, kept by the caller).
    #[inline]
    fn heading_error_along(
        &self,
        field: &Field,
        pose: &Pose2,
        direction: &Vector2<f64>,
        v: f64,
        here: &Vector2<f64>,
    ) -> f64 {
        let ahead = pose.position + direction * (v * self.horizon_s());
        let there = -field.gradient(&ahead);
        let cross = here.x * there.y - here.y * there.x;
        cross.atan2(here.dot(&there))
    }
}

/// How a local attractor travels with a person (section 5.4.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonAttractor {
    /// Angle from the person's heading, rad; positive is the person's left.
    pub angle_rad: f64,
    /// Distance from the person's centre, m.
    pub distance_m: f64,
    /// Nominal radius R_a of the attractor, m: its decay γ_a puts 30 % of the
    /// peak gradient at R_a (as γ_o is chosen in section 4.4.2); R_a is
    /// shrunk to the attractor–goal distance when that is smaller (eq. 5.26).
    pub radius_m: f64,
    /// α_a / α̃_a (0.99 in section 5.4.1).
    pub strength_ratio: f64,
}

/// Uses of the tracked person velocity beyond section 5.4.1 (both off by
/// default, which is the dissertation's controller).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PersonPrediction {
    /// Place each person where the tracked velocity puts them now, not where
    /// the (latency-delayed) reading saw them: `p + v (now − t_sample)`.
    /// Needs the time, i.e. [`PersonAvoidance::step_at`].
    pub latency_compensation: bool,
    /// Evaluate the look-ahead direction of eq. 5.27–5.28 in the field at
    /// `t_N`, with every person (and the attractor they carry) moved by
    /// `v N/f` along the tracked velocity, instead of in the field at `t`.
    pub people_in_lookahead: bool,
    /// When set to a reference speed `v_ref` (m/s), a person walking faster
    /// gets a repulsor (and attractor distance) stretched by `|v|/v_ref`: the
    /// field radius R_o of section 5.4.1 was tuned for one walking speed, and
    /// the time the base has to get out of the way scales with it.
    pub field_scaling_speed_m_s: Option<f64>,
}

/// What the base knows of one person this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PersonEstimate {
    /// Position of the person's centre, m.
    pub position: Point2<f64>,
    /// When it was measured, s.
    pub sampled_at_s: f64,
}

/// Per-person state of [`PersonAvoidance`].
#[derive(Debug, Clone, Copy)]
struct Track {
    last: Option<PersonEstimate>,
    velocity: Vector2<f64>,
    heading: Option<Vector2<f64>>,
    /// `x̃'/x'_a` of the person's attractor at its last placement: the
    /// start of the next saddle search.
    saddle_ratio: Option<f64>,
}

/// What [`PersonAvoidance::step`] computed from the pose and the field on
/// its last tick. The pose estimate arrives at its sensor's rate (20 Hz for
/// SLAM) and the people's at theirs (30 Hz), both slower than the 60 Hz
/// control loop, so on many ticks neither changed; then `−∇U` at the base and
/// its direction are the same numbers as before and are reused. Every change
/// of the field goes through [`PersonAvoidance::set_person`] or
/// [`PersonAvoidance::field_mut`], and both clear `valid`.
#[derive(Debug, Clone)]
struct TickCache {
    /// The pose position `desired` was computed at (bitwise equal to reuse).
    position: Point2<f64>,
    /// `−∇U` there and its direction angle.
    desired: Vector2<f64>,
    desired_angle: Option<f64>,
    /// The heading whose unit vector is `direction`.
    heading_rad: f64,
    direction: Vector2<f64>,
    /// Whether `desired` belongs to the field as it stands.
    valid: bool,
    /// The field at `t_N` for [`PersonPrediction::people_in_lookahead`].
    lookahead: Field,
    /// The attractor's angle from the person's heading and its (sin, cos).
    attractor_angle_rad: f64,
    attractor_sin_cos: (f64, f64),
}

/// Gradient tracking among walking people (section 5.4.1).
#[derive(Debug, Clone)]
pub struct PersonAvoidance {
    /// The inner tracker; its field holds the static sources followed by one
    /// repulsor (and, when `attractor` is set, one local attractor) per person.
    tracker: GradientTracker,
    /// Predictive speed limit; `None` disables it.
    pub predictive: Option<PredictiveLimit>,
    /// The attractor each person carries; `None` for the plain field.
    pub attractor: Option<PersonAttractor>,
    /// Repulsor template of a person (its centre is overwritten).
    pub person_repulsor: Repulsor,
    /// Time constant of the person-velocity filter, s.
    pub velocity_filter_s: f64,
    /// Velocity-based prediction (off: the dissertation's controller).
    pub prediction: PersonPrediction,
    now_s: Option<f64>,
    first_person_repulsor: usize,
    first_person_attractor: usize,
    tracks: Vec<Track>,
    gamma_30: f64,
    last_v: f64,
    /// Boxed: it holds the look-ahead field, and the controller is kept in enums.
    cache: Box<TickCache>,
}

/// Speed below which a person's heading is not updated, m/s.
const STANDING_SPEED_M_S: f64 = 0.1;

impl PersonAvoidance {
    /// A controller for `people` persons in `field` (whose static sources are
    /// kept). Allocates the per-person sources and tracks once, here.
    pub fn new(
        tracker: TrackerParams,
        mut field: Field,
        people: usize,
        person_repulsor: Repulsor,
        attractor: Option<PersonAttractor>,
        predictive: Option<PredictiveLimit>,
    ) -> Self {
        let first_person_repulsor = field.repulsors.len();
        let first_person_attractor = field.attractors.len();
        for _ in 0..people {
            field.repulsors.push(Repulsor { beta: 0.0, ..person_repulsor });
            if attractor.is_some() {
                field.attractors.push(LocalAttractor { center: Point2::origin(), alpha: 0.0, gamma: 1.0 });
            }
        }
        let lookahead = field.clone();
        Self {
            tracker: GradientTracker::new(tracker, field),
            predictive,
            attractor,
            person_repulsor,
            velocity_filter_s: 0.5,
            prediction: PersonPrediction::default(),
            now_s: None,
            first_person_repulsor,
            first_person_attractor,
            tracks: vec![Track { last: None, velocity: Vector2::zeros(), heading: None, saddle_ratio: None }; people],
            gamma_30: gamma_for_gradient_fraction(1.0, 0.3).unwrap_or(5.0),
            last_v: 0.0,
            cache: Box::new(TickCache {
                lookahead,
                position: Point2::origin(),
                desired: Vector2::zeros(),
                desired_angle: None,
                heading_rad: f64::NAN,
                direction: Vector2::zeros(),
                valid: false,
                attractor_angle_rad: f64::NAN,
                attractor_sin_cos: (f64::NAN, f64::NAN),
            }),
        }
    }

    /// The field as it stands after the last step.
    pub fn field(&self) -> &Field {
        &self.tracker.field
    }

    /// The field, to edit (e.g. a static source); the next step recomputes
    /// `−∇U` at the base instead of reusing the last tick's.
    pub fn field_mut(&mut self) -> &mut Field {
        self.cache.valid = false;
        &mut self.tracker.field
    }

    /// The inner gradient tracker (parameters and field).
    pub fn tracker(&self) -> &GradientTracker {
        &self.tracker
    }

    /// The unit vector of `heading_rad` (bitwise `Pose2::direction` of a
    /// pose with that heading) when the controller holds it: the heading of
    /// the last pose it steered from. Lets a caller that needs the same
    /// vector (the base supervisor) skip the sine and cosine.
    pub fn heading_direction(&self, heading_rad: f64) -> Option<Vector2<f64>> {
        (heading_rad.to_bits() == self.cache.heading_rad.to_bits()).then_some(self.cache.direction)
    }

    /// Whether the goal was reached.
    pub fn reached(&self) -> bool {
        self.tracker.reached()
    }

    /// Moves person `i`'s sources to `estimate`.
    #[inline]
    fn place_person(&mut self, i: usize, estimate: &PersonEstimate) {
        let track = &mut self.tracks[i];
        if let Some(last) = track.last {
            let dt = estimate.sampled_at_s - last.sampled_at_s;
            if dt > 0.0 {
                let measured = (estimate.position - last.position) / dt;
                let w = (dt / self.velocity_filter_s).min(1.0);
                track.velocity += (measured - track.velocity) * w;
            }
        }
        if estimate.sampled_at_s > track.last.map_or(f64::NEG_INFINITY, |l| l.sampled_at_s) {
            track.last = Some(*estimate);
        }
        if track.velocity.norm_squared() > STANDING_SPEED_M_S * STANDING_SPEED_M_S {
            track.heading = Some(track.velocity.normalize());
        }
        let heading = track.heading;
        let position = match self.now_s {
            Some(now) if self.prediction.latency_compensation => {
                estimate.position + track.velocity * (now - estimate.sampled_at_s).max(0.0)
            }
            _ => estimate.position,
        };
        self.set_person(i, &position, heading.as_ref());
    }

    /// Puts person `i`'s repulsor at `position` and, when the person's
    /// walking direction `heading` (unit) is known, its attractor at the set
    /// angle and distance, with `R_a = min(R_a, d_local-global)` (eq. 5.26)
    /// and α = ratio · α̃ for that placement. Without a heading the attractor
    /// is off. Called by `step`; public to draw the field at a given instant.
    #[inline]
    pub fn set_person(&mut self, i: usize, position: &Point2<f64>, heading: Option<&Vector2<f64>>) {
        if i >= self.tracks.len() {
            return;
        }
        self.cache.valid = false;
        let field = &mut self.tracker.field;
        let rep = &mut field.repulsors[self.first_person_repulsor + i];
        rep.center = *position;
        rep.beta = self.person_repulsor.beta;
        let stretch = match self.prediction.field_scaling_speed_m_s {
            Some(v_ref) if v_ref > 0.0 => (self.tracks[i].velocity.norm() / v_ref).max(1.0),
            _ => 1.0,
        };
        rep.gamma = self.person_repulsor.gamma / (stretch * stretch);
        let Some(mut pa) = self.attractor else { return };
        pa.distance_m *= stretch;
        pa.radius_m *= stretch;
        let att = &mut field.attractors[self.first_person_attractor + i];
        let Some(heading) = heading else {
            att.alpha = 0.0;
            return;
        };
        let cache = &mut *self.cache;
        if pa.angle_rad.to_bits() != cache.attractor_angle_rad.to_bits() {
            cache.attractor_angle_rad = pa.angle_rad;
            cache.attractor_sin_cos = pa.angle_rad.sin_cos();
        }
        let (s, c) = cache.attractor_sin_cos;
        let dir = Vector2::new(c * heading.x - s * heading.y, s * heading.x + c * heading.y);
        att.center = position + dir * pa.distance_m;
        let to_goal = (att.center - field.goal.position).norm();
        let radius = pa.radius_m.min(to_goal).max(1e-3);
        att.gamma = self.gamma_30 / (radius * radius);
        let track = &mut self.tracks[i];
        att.alpha = match critical_strength_near(&field.goal, &att.center, att.gamma, track.saddle_ratio) {
            Ok(c) if c.alpha_tilde.is_finite() => {
                track.saddle_ratio = Some(c.saddle_offset_m / c.attractor_offset_m);
                pa.strength_ratio * c.alpha_tilde
            }
            // No local minimum can form: use the strength at the nominal radius.
            _ => {
                track.saddle_ratio = None;
                0.0
            }
        };
    }

    /// One control tick. `people[i]` is the newest estimate of person i:
    /// `None` before the person was ever seen is ignored, `None` after it was
    /// seen (stale data) stops the base, as does a missing pose.
    pub fn step(&mut self, pose: Option<&Pose2>, people: &[Option<PersonEstimate>], dt: f64) -> PlanarTwist {
        self.now_s = None;
        self.step_inner(pose, people, dt)
    }

    /// [`Self::step`] at time `now_s` (the clock of the readings' sampling
    /// times), which [`PersonPrediction::latency_compensation`] needs.
    pub fn step_at(
        &mut self,
        now_s: f64,
        pose: Option<&Pose2>,
        people: &[Option<PersonEstimate>],
        dt: f64,
    ) -> PlanarTwist {
        self.now_s = Some(now_s);
        self.step_inner(pose, people, dt)
    }

    fn step_inner(&mut self, pose: Option<&Pose2>, people: &[Option<PersonEstimate>], dt: f64) -> PlanarTwist {
        let mut stale = false;
        for i in 0..self.tracks.len() {
            match people.get(i).copied().flatten() {
                // A new reading moves the person's sources; a repeated one
                // (the sensor is slower than the control loop) changes nothing.
                Some(e) if self.tracks[i].last.is_none_or(|l| e.sampled_at_s > l.sampled_at_s) => {
                    self.place_person(i, &e);
                }
                Some(_) => {}
                None => stale |= self.tracks[i].last.is_some(),
            }
        }
        let Some(pose) = pose.filter(|_| !stale) else {
            self.tracker.elapsed_s = 0.0;
            self.last_v = 0.0;
            return PlanarTwist::STOP;
        };
        let field = &self.tracker.field;
        let cache = &mut *self.cache;
        // Bitwise comparisons: a reused value is exactly the one recomputed.
        let same_position = pose.position.x.to_bits() == cache.position.x.to_bits()
            && pose.position.y.to_bits() == cache.position.y.to_bits();
        if !(cache.valid && same_position) {
            cache.position = pose.position;
            cache.desired = -field.gradient(&pose.position);
            cache.desired_angle = None;
            cache.valid = true;
        }
        if pose.heading_rad.to_bits() != cache.heading_rad.to_bits() {
            cache.heading_rad = pose.heading_rad;
            cache.direction = pose.direction();
        }
        let desired = cache.desired;
        let v_cap = match &self.predictive {
            Some(p) => {
                let lookahead = if self.prediction.people_in_lookahead {
                    let future = &mut cache.lookahead;
                    future.goal = field.goal;
                    future.repulsors.clone_from(&field.repulsors);
                    future.attractors.clone_from(&field.attractors);
                    future.tables.clone_from(&field.tables);
                    for (i, track) in self.tracks.iter().enumerate() {
                        let shift = track.velocity * p.horizon_s();
                        future.repulsors[self.first_person_repulsor + i].center += shift;
                        if self.attractor.is_some() {
                            future.attractors[self.first_person_attractor + i].center += shift;
                        }
                    }
                    &cache.lookahead
                } else {
                    field
                };
                let eps = p.heading_error_along(lookahead, pose, &cache.direction, self.last_v, &desired);
                p.capped(self.tracker.params.v_max_m_s, eps)
            }
            None => f64::INFINITY,
        };
        let angle = &mut cache.desired_angle;
        let cmd = self.tracker.track_toward(
            pose,
            &desired,
            || *angle.get_or_insert_with(|| desired.y.atan2(desired.x)),
            v_cap,
            dt,
        );
        self.last_v = cmd.v_m_s;
        cmd
    }
}

/// Circumnavigation sense around a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sense {
    /// Counter-clockwise (the shorter arc is ≤ π counter-clockwise).
    CounterClockwise,
    /// Clockwise.
    Clockwise,
}

/// Parameters of the workbench controller beyond gradient tracking.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkbenchParams {
    /// The escape acts when `λ_a · λ_r` is below `−cos(escape_cone_rad)`.
    pub escape_cone_rad: f64,
    /// ... and `r = ‖v_a‖/‖v_r‖` is within `[1/(1+band), 1+band]`.
    pub escape_band: f64,
    /// No escape within this distance of the goal, where the goal's weak
    /// pull is meant to balance the table's push, m.
    pub escape_off_near_goal_m: f64,
    /// Final heading at the goal, rad (None: no final turn).
    pub goal_heading_rad: Option<f64>,
    /// Heading tolerance of the final turn, rad.
    pub heading_tolerance_rad: f64,
    /// Scale the speed by `max(0, cos φ)`, φ the heading error (beyond the
    /// dissertation): eq. 4.19's profile alone orbits a goal that lies
    /// inside the turning radius `v/ω_max`; with the scaling the base turns
    /// before it drives on.
    pub align_speed: bool,
}

impl Default for WorkbenchParams {
    fn default() -> Self {
        Self {
            escape_cone_rad: 30f64.to_radians(),
            escape_band: 1.0,
            escape_off_near_goal_m: 0.3,
            goal_heading_rad: None,
            heading_tolerance_rad: 2f64.to_radians(),
            align_speed: false,
        }
    }
}

/// Gradient tracking around a workbench (section 5.3.1).
#[derive(Debug, Clone)]
pub struct Workbench {
    /// The inner tracker and its field (goal, operator repulsors, table).
    pub tracker: GradientTracker,
    /// Escape and final-turn parameters.
    pub params: WorkbenchParams,
    sense: Option<Sense>,
    escapes: u64,
    done: bool,
}

impl Workbench {
    /// A workbench controller; the sense is fixed at the first step.
    pub fn new(tracker: TrackerParams, field: Field, params: WorkbenchParams) -> Self {
        Self { tracker: GradientTracker::new(tracker, field), params, sense: None, escapes: 0, done: false }
    }

    /// The chosen sense (after the first step).
    pub fn sense(&self) -> Option<Sense> {
        self.sense
    }

    /// Ticks in which the local-minimum escape steered.
    pub fn escape_ticks(&self) -> u64 {
        self.escapes
    }

    /// Whether the goal pose (position and heading) was reached.
    pub fn reached(&self) -> bool {
        self.done
    }

    /// The shorter-arc sense from `from` to the goal around the first table
    /// (around the goal-to-base midpoint when there is no table): φ is the
    /// counter-clockwise angle from the base to the goal seen from the table
    /// centre, counter-clockwise when φ ≤ π (eq. 5.23).
    pub fn shorter_arc(field: &Field, from: &Point2<f64>) -> Sense {
        let center = field.tables.first().map_or(nalgebra::center(from, &field.goal.position), |t| t.center);
        let a = from - center;
        let b = field.goal.position - center;
        let phi = (a.x * b.y - a.y * b.x).atan2(a.dot(&b)).rem_euclid(2.0 * PI);
        if phi <= PI { Sense::CounterClockwise } else { Sense::Clockwise }
    }

    /// One control tick (None pose: stop).
    pub fn step(&mut self, pose: Option<&Pose2>, dt: f64) -> PlanarTwist {
        let Some(pose) = pose else {
            self.tracker.elapsed_s = 0.0;
            return PlanarTwist::STOP;
        };
        if self.done {
            return PlanarTwist::STOP;
        }
        let field = &self.tracker.field;
        let sense = *self.sense.get_or_insert_with(|| Self::shorter_arc(field, &pose.position));
        let x = &pose.position;
        // Eq. 5.22: attractive and repulsive velocities and the total direction.
        let v_a = -field.gradient_attractive(x);
        let v_r = -field.gradient_repulsive(x);
        let mut desired = v_a + v_r;
        let goal_distance = (field.goal.position - x).norm();
        let (na, nr) = (v_a.norm(), v_r.norm());
        if na > 1e-12 && nr > 1e-12 && goal_distance > self.params.escape_off_near_goal_m {
            let (la, lr) = (v_a / na, v_r / nr);
            let r = na / nr;
            let band = 1.0 + self.params.escape_band;
            if la.dot(&lr) < -self.params.escape_cone_rad.cos() && r < band && r > 1.0 / band {
                // Eq. 5.23–5.24: tangent versor, λ_t = M λ_r.
                let lt = match sense {
                    Sense::CounterClockwise => Vector2::new(-lr.y, lr.x),
                    Sense::Clockwise => Vector2::new(lr.y, -lr.x),
                };
                // Eq. 5.25 with the weight min(r, 1/r) ∈ (0, 1] on λ_t; the
                // rest goes to the total direction (not λ_a, which points into
                // the table when r < 1).
                let w = r.min(1.0 / r);
                let ld = if desired.norm() > 1e-12 { desired.normalize() } else { lt };
                desired = w * lt + (1.0 - w) * ld;
                self.escapes += 1;
            }
        }
        let mut cmd = self.tracker.track(pose, &desired, f64::INFINITY, dt);
        if !self.tracker.reached() {
            if self.params.align_speed {
                let n = desired.norm();
                let cos_phi = if n > 1e-12 { pose.direction().dot(&desired) / n } else { 1.0 };
                cmd.v_m_s *= cos_phi.max(0.0);
            }
            return cmd;
        }
        // At the goal position: turn in place to the goal heading.
        match self.params.goal_heading_rad {
            Some(h) => {
                let err = wrap_angle(h - pose.heading_rad);
                if err.abs() <= self.params.heading_tolerance_rad {
                    self.done = true;
                    return PlanarTwist::STOP;
                }
                let p = &self.tracker.params;
                PlanarTwist { v_m_s: 0.0, omega_rad_s: (p.gain * err).clamp(-p.omega_max_rad_s, p.omega_max_rad_s) }
            }
            None => {
                self.done = true;
                PlanarTwist::STOP
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Goal;

    #[test]
    fn wrap_keeps_angles_in_range() {
        for k in -20..20 {
            let a = wrap_angle(0.3 + k as f64 * PI);
            assert!(a > -PI && a <= PI);
        }
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn speed_profile_is_eq_4_19() {
        let goal = Goal { position: Point2::new(2.0, 0.0), sigma: 0.5 };
        let mut t = GradientTracker::new(TrackerParams::turtlebot(), Field::new(goal));
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let c = t.step(Some(&pose), 0.1);
        assert!((c.v_m_s - 0.015).abs() < 1e-12 && c.omega_rad_s.abs() < 1e-12);
        for _ in 0..20 {
            t.step(Some(&pose), 0.1);
        }
        assert!((t.step(Some(&pose), 0.1).v_m_s - 0.1).abs() < 1e-12);
        let near = Pose2::new(2.0 - 0.01, 0.0, 0.0);
        let c = t.step(Some(&near), 0.1);
        assert!((c.v_m_s - (2.0f64 * 0.15 * 0.01).sqrt()).abs() < 1e-12 || t.reached());
        // Heading error saturates ω; stale pose stops.
        let back = Pose2::new(0.0, 0.0, PI - 0.1);
        assert!((t.step(Some(&back), 0.1).omega_rad_s.abs() - 2.84).abs() < 1e-12);
        assert_eq!(t.step(None, 0.1), PlanarTwist::STOP);
    }

    #[test]
    fn predictive_factor_is_the_sigmoid_of_5_28() {
        let p = PredictiveLimit::tiago();
        assert!((p.factor(PI / 8.0) - 0.5).abs() < 1e-12);
        assert!((p.factor(0.0) - 1.0 / (1.0 + (-3.0f64).exp())).abs() < 1e-12);
        assert!(p.factor(PI / 4.0) < 0.05);
        assert!((p.horizon_s() - 0.5).abs() < 1e-12);
    }

    /// The person controller's tick cache never reuses `−∇U` wrongly: with
    /// the field edited (`field_mut`) and the edit undone ticks later, and with new
    /// readings in between, every command equals that of a copy stepped
    /// with its cache cleared.
    #[test]
    fn tick_cache_sees_edits_and_their_undoing() {
        let goal = Goal { position: Point2::new(4.0, 0.0), sigma: 0.5 };
        let rep = Repulsor { center: Point2::origin(), beta: 3.0, gamma: 1.7 };
        let attractor = PersonAttractor { angle_rad: 0.8, distance_m: 2.5, radius_m: 2.5, strength_ratio: 0.99 };
        let tracker = TrackerParams { v_max_m_s: 0.3, omega_max_rad_s: 1.2, ..TrackerParams::turtlebot() };
        let mut field = Field::new(goal);
        field.repulsors.push(Repulsor { center: Point2::new(1.5, 0.3), beta: 1.0, gamma: 4.0 });
        let mut c = PersonAvoidance::new(tracker, field, 1, rep, Some(attractor), Some(PredictiveLimit::tiago()));
        for k in 0..120 {
            let pose = Pose2::new(0.01 * (k / 3) as f64, 0.0, 0.0);
            let sampled = (k / 2) as f64 / 30.0;
            let person = [Some(PersonEstimate { position: Point2::new(3.0 - sampled, 0.4), sampled_at_s: sampled })];
            // The static repulsor switched off and on again, out of step
            // with the readings.
            if k % 7 == 3 {
                c.field_mut().repulsors[0].beta = 0.0;
            }
            if k % 7 == 5 {
                c.field_mut().repulsors[0].beta = 1.0;
            }
            let mut fresh = c.clone();
            fresh.cache.valid = false;
            assert_eq!(
                c.step(Some(&pose), &person, 1.0 / 60.0),
                fresh.step(Some(&pose), &person, 1.0 / 60.0),
                "tick {k}"
            );
        }
    }

    #[test]
    fn aligned_speed_turns_before_it_drives() {
        let goal = Goal { position: Point2::new(2.0, 0.0), sigma: 0.5 };
        let tracker = TrackerParams { v_max_m_s: 0.3, omega_max_rad_s: 1.2, ..TrackerParams::turtlebot() };
        let aligned = WorkbenchParams { align_speed: true, ..WorkbenchParams::default() };
        for (heading, cos_phi) in [(0.0, 1.0), (PI / 3.0, 0.5), (PI / 2.0, 0.0), (2.5, 0.0)] {
            let pose = Pose2::new(0.0, 0.0, heading);
            let mut plain = Workbench::new(tracker, Field::new(goal), WorkbenchParams::default());
            let mut scaled = Workbench::new(tracker, Field::new(goal), aligned);
            let (p, a) = (plain.step(Some(&pose), 0.5), scaled.step(Some(&pose), 0.5));
            assert!(p.v_m_s > 0.0 && (a.v_m_s - p.v_m_s * cos_phi).abs() < 1e-12, "heading {heading}: {p:?} {a:?}");
            assert_eq!(a.omega_rad_s, p.omega_rad_s);
        }
    }

    #[test]
    fn shorter_arc_sense() {
        let mut f = Field::new(Goal { position: Point2::new(0.0, 2.0), sigma: 1.0 });
        f.tables.push(crate::field::TableField {
            center: Point2::origin(),
            heading_rad: 0.0,
            half_size: Vector2::new(1.0, 0.5),
            k: 1.0,
            gamma: 17.0,
        });
        assert_eq!(Workbench::shorter_arc(&f, &Point2::new(2.0, -0.1)), Sense::CounterClockwise);
        assert_eq!(Workbench::shorter_arc(&f, &Point2::new(-2.0, -0.1)), Sense::Clockwise);
    }
}
