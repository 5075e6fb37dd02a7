//! Navigation around the workbench (section 5.3.1): direction
//! `λ_d = −∇U/‖∇U‖` (eq. 5.22), circumnavigation sense by the shorter arc,
//! escape from local minima along the tangent versor (eq. 5.23–5.25), and a
//! final turn to the goal heading.

use std::f64::consts::PI;

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use recell_core::planar::{PlanarTwist, Pose2, wrap_angle};

use super::{GradientTracker, TrackerParams};
use crate::field::Field;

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
