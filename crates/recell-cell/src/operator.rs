//! The simulated operator: walks between the spots of the zones it works in
//! (around the table through the cell's corner waypoints), changes tools at
//! the tool board, and while working reaches into the zone again and again
//! (out, hold, back, rest). Its skeleton is the ground truth the Kinect models
//! sample.

use nalgebra::{Point2, Point3};
use recell_core::skeleton::SkeletonFrame;
use recell_sim::arm::operator::{ReachMotion, Side};

/// Height of the SpineBase joint when standing, m.
const SPINE_BASE_HEIGHT_M: f64 = 0.95;
/// Reach timing inside one period: out, back and rest, s.
const EXTEND_S: f64 = 0.8;
const RETRACT_S: f64 = 0.8;
const REST_S: f64 = 0.6;
/// The walking path keeps this far from the table's edge, m.
const TABLE_MARGIN_M: f64 = 0.15;

/// What the operator is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Activity {
    /// Standing.
    Standing,
    /// Walking to the end of the path.
    Walking,
    /// Reaching for `target` every `period_s` since `since_s`.
    Working {
        /// Hand target in the world, m.
        target: Point3<f64>,
        /// When work started, s.
        since_s: f64,
        /// One reach every, s.
        period_s: f64,
    },
}

/// The simulated operator's true state.
#[derive(Debug, Clone)]
pub struct SimOperator {
    /// Position on the floor, m.
    pub position: Point2<f64>,
    /// Body heading, rad.
    pub facing_rad: f64,
    /// Walking speed, m/s.
    pub speed_m_s: f64,
    /// Current activity.
    pub activity: Activity,
    /// A reach beyond the plan (a sudden reach towards the robot) that
    /// replaces the current activity's arm motion while it lasts.
    pub sudden: Option<ReachMotion>,
    path: Vec<Point2<f64>>,
    corners: Vec<Point2<f64>>,
    table_center: Point2<f64>,
    table_half: [f64; 2],
}

impl SimOperator {
    /// An operator standing at `start`, facing +y (towards a table south of it).
    pub fn new(
        start: Point2<f64>,
        speed_m_s: f64,
        corners: Vec<Point2<f64>>,
        table_center: Point2<f64>,
        table_size: [f64; 2],
    ) -> Self {
        Self {
            position: start,
            facing_rad: std::f64::consts::FRAC_PI_2,
            speed_m_s,
            activity: Activity::Standing,
            sudden: None,
            path: Vec::with_capacity(corners.len() + 1),
            corners,
            table_center,
            table_half: [table_size[0] / 2.0 + TABLE_MARGIN_M, table_size[1] / 2.0 + TABLE_MARGIN_M],
        }
    }

    /// Starts walking to `goal`, around the table through the corner
    /// waypoints when the straight line would cross it.
    pub fn walk_to(&mut self, goal: Point2<f64>) {
        self.path.clear();
        if self.crosses_table(&self.position, &goal) && !self.corners.is_empty() {
            let forward = self.route_length(self.corners.iter(), &goal);
            let backward = self.route_length(self.corners.iter().rev(), &goal);
            let corners = self.corners.clone();
            if forward <= backward {
                self.path.extend(corners.iter());
            } else {
                self.path.extend(corners.iter().rev());
            }
        }
        self.path.push(goal);
        self.activity = Activity::Walking;
    }

    fn route_length<'a>(&self, corners: impl Iterator<Item = &'a Point2<f64>>, goal: &Point2<f64>) -> f64 {
        let mut at = self.position;
        let mut length = 0.0;
        for c in corners {
            length += (c - at).norm();
            at = *c;
        }
        length + (goal - at).norm()
    }

    /// Whether the segment passes over the table (grown by the margin).
    fn crosses_table(&self, a: &Point2<f64>, b: &Point2<f64>) -> bool {
        // Liang–Barsky clipping of the segment against the rectangle.
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let d = b - a;
        let lo = [self.table_center.x - self.table_half[0], self.table_center.y - self.table_half[1]];
        let hi = [self.table_center.x + self.table_half[0], self.table_center.y + self.table_half[1]];
        for axis in 0..2 {
            let (p, q_lo, q_hi) = (d[axis], a[axis] - lo[axis], hi[axis] - a[axis]);
            for (pp, qq) in [(-p, q_lo), (p, q_hi)] {
                if pp.abs() < 1e-12 {
                    if qq < 0.0 {
                        return false;
                    }
                } else {
                    let r = qq / pp;
                    if pp < 0.0 {
                        t0 = t0.max(r);
                    } else {
                        t1 = t1.min(r);
                    }
                }
            }
        }
        t0 < t1
    }

    /// Whether the walk is over.
    pub fn arrived(&self) -> bool {
        self.path.is_empty()
    }

    /// Turns to face a point.
    pub fn face(&mut self, p: &Point2<f64>) {
        let d = p - self.position;
        if d.norm() > 1e-9 {
            self.facing_rad = d.y.atan2(d.x);
        }
    }

    /// Starts working: a reach towards `target` every `period_s`.
    pub fn start_work(&mut self, target: Point3<f64>, now_s: f64, period_s: f64) {
        self.face(&Point2::new(target.x, target.y));
        self.activity = Activity::Working { target, since_s: now_s, period_s };
    }

    /// Stops working or walking.
    pub fn stand(&mut self) {
        self.activity = Activity::Standing;
    }

    /// Advances the walk by `dt`.
    pub fn step(&mut self, dt: f64) {
        if self.activity != Activity::Walking {
            return;
        }
        let mut budget = self.speed_m_s * dt;
        while budget > 0.0 {
            let Some(next) = self.path.first().copied() else { break };
            let d = next - self.position;
            let n = d.norm();
            if n > 1e-12 {
                self.facing_rad = d.y.atan2(d.x);
            }
            if n <= budget {
                self.position = next;
                budget -= n;
                self.path.remove(0);
            } else {
                self.position += d * (budget / n);
                budget = 0.0;
            }
        }
        if self.path.is_empty() {
            self.activity = Activity::Standing;
        }
    }

    /// The hand target of the current reach and the reach itself, if working.
    fn reach_at(&self, t: f64) -> ReachMotion {
        let spine = [self.position.x, self.position.y, SPINE_BASE_HEIGHT_M];
        let facing_deg = self.facing_rad.to_degrees();
        match self.activity {
            Activity::Working { target, since_s, period_s } => {
                let cycle = ((t - since_s) / period_s).floor().max(0.0);
                let start_s = since_s + cycle * period_s;
                ReachMotion {
                    spine_base_m: spine,
                    facing_deg,
                    arm: Side::Right,
                    target_m: [target.x, target.y, target.z],
                    start_s,
                    extend_s: EXTEND_S,
                    hold_s: (period_s - EXTEND_S - RETRACT_S - REST_S).max(0.0),
                    retract_s: RETRACT_S,
                }
            }
            _ => ReachMotion {
                spine_base_m: spine,
                facing_deg,
                arm: Side::Right,
                target_m: [self.position.x + 0.3, self.position.y, 1.0],
                start_s: f64::INFINITY,
                extend_s: EXTEND_S,
                hold_s: 0.0,
                retract_s: RETRACT_S,
            },
        }
    }

    /// Starts a sudden reach at `now_s` towards `target` (the hand goes as
    /// far as the arm does), extending in `extend_s`, held `hold_s`.
    pub fn reach_suddenly(&mut self, target: Point3<f64>, now_s: f64, extend_s: f64, hold_s: f64) {
        let d = Point2::new(target.x, target.y) - self.position;
        let facing_deg = if d.norm() > 1e-9 { d.y.atan2(d.x).to_degrees() } else { self.facing_rad.to_degrees() };
        self.sudden = Some(ReachMotion {
            spine_base_m: [self.position.x, self.position.y, SPINE_BASE_HEIGHT_M],
            facing_deg,
            arm: Side::Right,
            target_m: [target.x, target.y, target.z],
            start_s: now_s,
            extend_s,
            hold_s,
            retract_s: extend_s,
        });
    }

    /// The true skeleton at `t` (world frame).
    pub fn skeleton_at(&self, t: f64) -> SkeletonFrame {
        self.motion_at(t).skeleton_at(t)
    }

    /// The reach whose skeleton [`skeleton_at`](Self::skeleton_at) draws
    /// at `t`: a sudden reach under way, else the work's (or the rest's).
    pub fn motion_at(&self, t: f64) -> ReachMotion {
        match self.sudden {
            Some(r) if t >= r.start_s && t <= r.end_s() => {
                // The body moves on (a walk goes on); the arm reaches.
                let mut r = r;
                r.spine_base_m = [self.position.x, self.position.y, SPINE_BASE_HEIGHT_M];
                r
            }
            _ => self.reach_at(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn op() -> SimOperator {
        SimOperator::new(
            Point2::new(0.0, -0.9),
            1.0,
            vec![Point2::new(1.35, -0.9), Point2::new(1.35, 0.8)],
            Point2::origin(),
            [1.9, 1.3],
        )
    }

    #[test]
    fn walks_along_the_side_in_a_straight_line_and_around_the_table_otherwise() {
        let mut o = op();
        o.walk_to(Point2::new(-0.6, -0.9));
        let mut t: f64 = 0.0;
        while !o.arrived() {
            o.step(0.01);
            t += 0.01;
            assert!((o.position.y + 0.9).abs() < 1e-9);
        }
        assert!((t - 0.6).abs() < 0.02, "0.6 m at 1 m/s took {t}");
        o.walk_to(Point2::new(1.35, 1.3));
        let mut max_x: f64 = 0.0;
        while !o.arrived() {
            o.step(0.01);
            max_x = max_x.max(o.position.x);
            // Never over the table.
            assert!(!(o.position.x.abs() < 0.95 && o.position.y.abs() < 0.65), "{:?}", o.position);
        }
        assert!((max_x - 1.35).abs() < 1e-9);
        assert!((o.position - Point2::new(1.35, 1.3)).norm() < 1e-9);
    }

    #[test]
    fn a_working_operator_reaches_towards_the_target_periodically() {
        let mut o = op();
        let target = Point3::new(0.0, -0.2, 1.0);
        o.start_work(target, 10.0, 6.0);
        let hand = |o: &SimOperator, t: f64| {
            let f = o.skeleton_at(t);
            f.joints[recell_core::skeleton::JointId::HandTipRight.index()]
        };
        let rest = hand(&o, 10.0);
        let out = hand(&o, 12.0);
        let rest_again = hand(&o, 15.8);
        let out_again = hand(&o, 18.0);
        assert!((out - target).norm() < (rest - target).norm() - 0.2);
        assert!((out_again - out).norm() < 1e-9);
        assert!((rest_again - rest).norm() < 0.05);
    }

    #[test]
    fn a_sudden_reach_points_the_hand_at_the_robot_and_ends() {
        let mut o = op();
        let tool = Point3::new(0.6, -0.5, 1.1);
        o.reach_suddenly(tool, 5.0, 0.3, 1.0);
        let hand =
            |o: &SimOperator, t: f64| o.skeleton_at(t).joints[recell_core::skeleton::JointId::HandTipRight.index()];
        let before = hand(&o, 4.9);
        let out = hand(&o, 5.6);
        let after = hand(&o, 7.0);
        assert!((out - tool).norm() < (before - tool).norm() - 0.3, "{out} {before}");
        assert!((after - before).norm() < 1e-9);
    }
}
