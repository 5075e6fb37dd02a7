//! Gradient tracking past walking people (section 5.4.1): a repulsor and a
//! local attractor travel with each person, `R_a = min(R_a, d_local-global)`
//! (eq. 5.26), α = ratio · α̃ recomputed every tick, and the predictive speed
//! limit.

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use recell_core::planar::{PlanarTwist, Pose2};

use super::{GradientTracker, PredictiveLimit, TrackerParams};
use crate::analysis::{critical_strength_near, gamma_for_gradient_fraction};
use crate::angle::atan2;
use crate::field::{Field, LocalAttractor, Repulsor};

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
            || *angle.get_or_insert_with(|| atan2(desired.y, desired.x)),
            v_cap,
            dt,
        );
        self.last_v = cmd.v_m_s;
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Goal;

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
}
