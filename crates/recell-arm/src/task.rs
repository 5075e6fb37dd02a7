//! The task cycle of section 5.4.3: from home the TCP moves in a straight
//! line to the position above the bolt, stays there while the bolt is
//! unscrewed (12 s), lifts vertically, and returns home.
//!
//! Each move follows a straight line with a quintic (minimum-jerk) timing
//! law. The cycle's clock can run slower than real time (`rate` < 1): the
//! simulation slows it while the repulsion acts or the supervisor limits the
//! arm, so the reference waits for the robot instead of running away from
//! it ("the robot can temporarily halt its current action"). A move ends when
//! its time is over and the TCP is within tolerance of its end; the wait
//! counts only while the TCP is over the bolt. A lift whose end the TCP
//! does not reach `lift_stall_s` after its time (the clock running) ends
//! where the TCP got to: the lift is clearance above a finished bolt, and
//! its end can lie beyond the arm's reach when the base stands a little off
//! its station. An approach whose end the TCP does not reach
//! `approach_stall_s` after its time is abandoned: the TCP returns home from
//! where it got to, no bolt is unscrewed, and the cycle ends
//! [`TaskCycle::abandoned`] (the bolt is out of reach from where the base
//! stands).

use nalgebra::{Isometry3, Point3, Vector3, Vector6};
use recell_kin::ik::straight_line;
use serde::{Deserialize, Serialize};

use crate::ArmError;

/// The task's geometry and timing (base frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskCycleParams {
    /// TCP position above the bolt, m (robot base frame).
    pub above_bolt_m: [f64; 3],
    /// Duration of the move from home to above the bolt, s.
    pub approach_s: f64,
    /// Time over the bolt, s (12 in 5.4.3).
    pub wait_s: f64,
    /// Height of the vertical lift, m.
    pub lift_m: f64,
    /// Duration of the lift, s.
    pub lift_s: f64,
    /// Duration of the move back home, s.
    pub return_s: f64,
    /// A move is complete when the TCP is this close to its end, m.
    pub position_tolerance_m: f64,
    /// How long a lift may stay short of its end after its time is over
    /// (clock time, so a paused clock does not count), s; then the return
    /// starts from where the TCP is. None: the lift waits for its end.
    #[serde(default)]
    pub lift_stall_s: Option<f64>,
    /// How long an approach may stay short of its end after its time is
    /// over, counting only the time the clock runs at full rate (nothing
    /// holds the arm back), s; then the cycle is abandoned and the TCP
    /// returns home from where it is. None: the approach waits for its end.
    #[serde(default)]
    pub approach_stall_s: Option<f64>,
}

/// Where in the cycle the robot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Home → above the bolt.
    Approach,
    /// Over the bolt (unscrewing).
    Wait,
    /// Vertical lift.
    Lift,
    /// Back home.
    Return,
    /// Cycle complete.
    Done,
}

/// The task cycle's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskCycle {
    params: TaskCycleParams,
    home: Isometry3<f64>,
    phase: Phase,
    phase_clock_s: f64,
    /// Clock time the current move has been over its time without reaching its end, s.
    overdue_s: f64,
    /// Where a lift cut short ended (the return starts there).
    lift_end: Option<Point3<f64>>,
    /// Where an abandoned approach stopped (the return starts there).
    abandoned_at: Option<Point3<f64>>,
    elapsed_s: f64,
    completed_at_s: Option<f64>,
}

impl TaskCycle {
    /// A cycle starting now from the TCP pose `home_tcp_in_base`; the
    /// orientation of home is kept throughout.
    pub fn new(params: TaskCycleParams, home_tcp_in_base: Isometry3<f64>) -> Result<Self, ArmError> {
        for (v, what) in [
            (params.approach_s, "approach_s"),
            (params.wait_s, "wait_s"),
            (params.lift_s, "lift_s"),
            (params.return_s, "return_s"),
            (params.position_tolerance_m, "position_tolerance_m"),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ArmError::Config(format!("task {what} must be a non-negative number, got {v}")));
            }
        }
        for (v, what) in [(params.lift_stall_s, "lift_stall_s"), (params.approach_stall_s, "approach_stall_s")] {
            if v.is_some_and(|v| !(v.is_finite() && v >= 0.0)) {
                return Err(ArmError::Config(format!("task {what} must be a non-negative number, got {v:?}")));
            }
        }
        if !params.above_bolt_m.iter().all(|v| v.is_finite()) || !params.lift_m.is_finite() {
            return Err(ArmError::Config("task positions must be finite".into()));
        }
        Ok(Self {
            params,
            home: home_tcp_in_base,
            phase: Phase::Approach,
            phase_clock_s: 0.0,
            overdue_s: 0.0,
            lift_end: None,
            abandoned_at: None,
            elapsed_s: 0.0,
            completed_at_s: None,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &TaskCycleParams {
        &self.params
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Real time since the start, s.
    pub fn elapsed_s(&self) -> f64 {
        self.elapsed_s
    }

    /// When the cycle completed (real time since the start), if it has.
    pub fn completed_at_s(&self) -> Option<f64> {
        self.completed_at_s
    }

    /// How far short of its end the lift stopped, m, when it was cut short
    /// (see [`TaskCycleParams::lift_stall_s`]).
    pub fn lift_short_by_m(&self) -> Option<f64> {
        self.lift_end.map(|p| (self.planned_lift_point() - p).norm())
    }

    /// Whether the approach was abandoned (see
    /// [`TaskCycleParams::approach_stall_s`]): the cycle ends without its
    /// work done.
    pub fn abandoned(&self) -> bool {
        self.abandoned_at.is_some()
    }

    /// How far short of the position above the bolt an abandoned approach
    /// stopped, m.
    pub fn approach_short_by_m(&self) -> Option<f64> {
        self.abandoned_at.map(|p| (self.bolt_point() - p).norm())
    }

    /// The cycle's duration with perfect tracking and no interruption, s.
    pub fn nominal_duration_s(&self) -> f64 {
        self.params.approach_s + self.params.wait_s + self.params.lift_s + self.params.return_s
    }

    fn home_point(&self) -> Point3<f64> {
        Point3::from(self.home.translation.vector)
    }

    fn bolt_point(&self) -> Point3<f64> {
        let b = self.params.above_bolt_m;
        Point3::new(b[0], b[1], b[2])
    }

    fn planned_lift_point(&self) -> Point3<f64> {
        self.bolt_point() + Vector3::new(0.0, 0.0, self.params.lift_m)
    }

    /// Where the return starts: where an abandoned approach or a lift cut
    /// short stopped, else the lift's planned end.
    fn return_start(&self) -> Point3<f64> {
        self.abandoned_at.or(self.lift_end).unwrap_or_else(|| self.planned_lift_point())
    }

    /// Start, end and duration of the current move (a zero-length move for the wait).
    fn segment(&self) -> (Point3<f64>, Point3<f64>, f64) {
        match self.phase {
            Phase::Approach => (self.home_point(), self.bolt_point(), self.params.approach_s),
            Phase::Wait => (self.bolt_point(), self.bolt_point(), self.params.wait_s),
            Phase::Lift => (self.bolt_point(), self.planned_lift_point(), self.params.lift_s),
            Phase::Return | Phase::Done => (self.return_start(), self.home_point(), self.params.return_s),
        }
    }

    /// The desired TCP pose and twist now; the twist is the timing law's
    /// velocity times the clock `rate` the cycle will advance with.
    pub fn reference(&self, rate: f64) -> (Isometry3<f64>, Vector6<f64>) {
        let (start, end, duration) = self.segment();
        let (p, v) = if self.phase == Phase::Done {
            (end, Vector3::zeros())
        } else {
            straight_line(&start, &end, duration, self.phase_clock_s)
        };
        let mut target = self.home;
        target.translation.vector = p.coords;
        let v = v * rate.clamp(0.0, 1.0);
        (target, Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0))
    }

    /// Advances by `dt` of real time with the clock running at `rate`
    /// (0..=1), given where the TCP is now (base frame).
    pub fn advance(&mut self, dt: f64, tcp_in_base: &Point3<f64>, rate: f64) {
        if self.phase == Phase::Done {
            return;
        }
        self.elapsed_s += dt;
        let (_, end, duration) = self.segment();
        let at_end = (tcp_in_base - end).norm() <= self.params.position_tolerance_m;
        let rate = if rate.is_finite() { rate.clamp(0.0, 1.0) } else { 0.0 };
        if self.phase == Phase::Wait {
            if at_end {
                self.phase_clock_s += dt * rate;
            }
        } else {
            self.phase_clock_s = (self.phase_clock_s + dt * rate).min(duration);
        }
        let mut cut_short = false;
        let overdue = self.phase_clock_s >= duration && !at_end;
        if self.phase == Phase::Lift && overdue {
            self.overdue_s += dt * rate;
            if self.params.lift_stall_s.is_some_and(|limit| self.overdue_s >= limit) {
                self.lift_end = Some(*tcp_in_base);
                cut_short = true;
            }
        }
        // An approach held back (the clock slowed by the repulsion or the
        // supervisor: someone is near) is not stalled; only one the arm
        // cannot finish unhindered is.
        if self.phase == Phase::Approach && overdue && rate >= 1.0 {
            self.overdue_s += dt;
            if self.params.approach_stall_s.is_some_and(|limit| self.overdue_s >= limit) {
                self.abandoned_at = Some(*tcp_in_base);
                cut_short = true;
            }
        }
        if self.phase_clock_s >= duration && (at_end || cut_short) {
            self.overdue_s = 0.0;
            self.phase = match self.phase {
                Phase::Approach if self.abandoned_at.is_some() => Phase::Return,
                Phase::Approach => Phase::Wait,
                Phase::Wait => Phase::Lift,
                Phase::Lift => Phase::Return,
                Phase::Return | Phase::Done => Phase::Done,
            };
            self.phase_clock_s = 0.0;
            if self.phase == Phase::Done {
                self.completed_at_s = Some(self.elapsed_s);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> TaskCycleParams {
        TaskCycleParams {
            above_bolt_m: [0.5, -0.2, 0.2],
            approach_s: 3.0,
            wait_s: 12.0,
            lift_m: 0.1,
            lift_s: 1.0,
            return_s: 3.0,
            position_tolerance_m: 0.005,
            lift_stall_s: None,
            approach_stall_s: None,
        }
    }

    /// The TCP cannot go past `wall_x`, the clock at `rate`.
    fn run_behind_wall(
        params: TaskCycleParams,
        wall_x: f64,
        steps: usize,
        rate: f64,
    ) -> (TaskCycle, Vec<Phase>, Point3<f64>) {
        run_limited(params, steps, rate, |tcp| tcp.x = tcp.x.min(wall_x))
    }

    #[test]
    fn an_approach_beyond_reach_is_abandoned_after_its_stall_time_and_the_return_goes_home() {
        // The position above the bolt (x = 0.5) lies 5 cm beyond what the arm reaches (0.45).
        let (waiting, phases, _) = run_behind_wall(params(), 0.45, 40_000, 1.0);
        assert_eq!(phases, [Phase::Approach], "without a stall time it waits");
        assert!(!waiting.abandoned());
        let give_up = TaskCycleParams { approach_stall_s: Some(2.0), ..params() };
        let (task, phases, tcp) = run_behind_wall(give_up, 0.45, 40_000, 1.0);
        assert_eq!(phases, [Phase::Approach, Phase::Return, Phase::Done], "no wait and no lift");
        assert!(task.abandoned());
        assert!((task.approach_short_by_m().unwrap() - 0.05).abs() < 1e-9);
        assert_eq!(task.lift_short_by_m(), None);
        // Approach 3 s plus the 2 s stall, return 3 s, home again.
        let done = task.completed_at_s().unwrap();
        assert!((done - 8.0).abs() < 0.01, "{done}");
        assert!((tcp - Point3::new(0.3, 0.0, 0.25)).norm() < 1e-9);
        // Nor is one held back: with the clock slowed it waits.
        let (held, phases, _) = run_behind_wall(give_up, 0.45, 40_000, 0.5);
        assert_eq!(phases, [Phase::Approach]);
        assert!(!held.abandoned());
        // A reachable approach is not affected by the stall time.
        let (task, _, _) = run_behind_wall(give_up, 1.0, 40_000, 1.0);
        assert!(!task.abandoned());
        assert!((task.completed_at_s().unwrap() - 19.0).abs() < 0.01);
        assert!(
            TaskCycle::new(TaskCycleParams { approach_stall_s: Some(-1.0), ..params() }, Isometry3::identity())
                .is_err()
        );
    }

    /// Follows the reference perfectly with the clock at `rate`, except
    /// that `limit` keeps the TCP out of what the arm cannot reach; returns
    /// the cycle, the phases seen and the TCP at the end.
    fn run_limited(
        params: TaskCycleParams,
        steps: usize,
        rate: f64,
        limit: impl Fn(&mut Point3<f64>),
    ) -> (TaskCycle, Vec<Phase>, Point3<f64>) {
        let home = Isometry3::translation(0.3, 0.0, 0.25);
        let mut task = TaskCycle::new(params, home).unwrap();
        let mut phases = vec![task.phase()];
        let mut tcp = Point3::new(0.3, 0.0, 0.25);
        for _ in 0..steps {
            let (target, _) = task.reference(1.0);
            tcp = Point3::from(target.translation.vector);
            limit(&mut tcp);
            task.advance(1e-3, &tcp, rate);
            if *phases.last().unwrap() != task.phase() {
                phases.push(task.phase());
            }
        }
        (task, phases, tcp)
    }

    /// The TCP cannot rise above `ceiling_z`.
    fn run_under_ceiling(
        params: TaskCycleParams,
        ceiling_z: f64,
        steps: usize,
    ) -> (TaskCycle, Vec<Phase>, Point3<f64>) {
        run_limited(params, steps, 1.0, |tcp| tcp.z = tcp.z.min(ceiling_z))
    }

    #[test]
    fn a_lift_beyond_reach_is_cut_short_after_its_stall_time_and_the_return_goes_home() {
        // The lift's end (z = 0.3) lies 4 cm above what the arm can reach (0.26).
        let (waiting, phases, _) = run_under_ceiling(params(), 0.26, 40_000);
        assert_eq!(phases, [Phase::Approach, Phase::Wait, Phase::Lift], "without a stall time it waits");
        assert_eq!(waiting.lift_short_by_m(), None);
        let cut = TaskCycleParams { lift_stall_s: Some(2.0), ..params() };
        let (task, phases, tcp) = run_under_ceiling(cut, 0.26, 40_000);
        assert_eq!(phases, [Phase::Approach, Phase::Wait, Phase::Lift, Phase::Return, Phase::Done]);
        assert!((task.lift_short_by_m().unwrap() - 0.04).abs() < 1e-9);
        // Approach 3 s, wait 12 s, lift 1 s plus the 2 s stall, return 3 s.
        let done = task.completed_at_s().unwrap();
        assert!((done - 21.0).abs() < 0.01, "{done}");
        assert!((tcp - Point3::new(0.3, 0.0, 0.25)).norm() < 1e-9);
        // A reachable lift is not affected by the stall time.
        let (task, _, _) = run_under_ceiling(cut, 1.0, 40_000);
        assert_eq!(task.lift_short_by_m(), None);
        assert!((task.completed_at_s().unwrap() - 19.0).abs() < 0.01);
        assert!(
            TaskCycle::new(TaskCycleParams { lift_stall_s: Some(f64::NAN), ..params() }, Isometry3::identity())
                .is_err()
        );
    }

    #[test]
    fn perfect_tracking_completes_on_schedule_through_every_phase() {
        let home = Isometry3::translation(0.3, 0.0, 0.5);
        let mut task = TaskCycle::new(params(), home).unwrap();
        let dt = 1e-3;
        let mut phases = vec![task.phase()];
        let mut tcp = Point3::new(0.3, 0.0, 0.5);
        for _ in 0..30_000 {
            let (target, _) = task.reference(1.0);
            tcp = Point3::from(target.translation.vector);
            task.advance(dt, &tcp, 1.0);
            if *phases.last().unwrap() != task.phase() {
                phases.push(task.phase());
            }
        }
        assert_eq!(phases, [Phase::Approach, Phase::Wait, Phase::Lift, Phase::Return, Phase::Done]);
        let done = task.completed_at_s().unwrap();
        assert!((done - task.nominal_duration_s()).abs() < 0.01, "{done}");
        assert!((tcp - Point3::new(0.3, 0.0, 0.5)).norm() < 1e-9);
    }

    #[test]
    fn the_wait_counts_only_over_the_bolt_and_a_paused_clock_waits() {
        let home = Isometry3::translation(0.3, 0.0, 0.5);
        let mut task = TaskCycle::new(params(), home).unwrap();
        // Paused clock: the reference does not move.
        let (before, _) = task.reference(0.0);
        for _ in 0..1000 {
            task.advance(1e-3, &Point3::new(0.3, 0.0, 0.5), 0.0);
        }
        let (after, ff) = task.reference(0.0);
        assert_eq!(before, after);
        assert_eq!(ff, Vector6::zeros());
        // Run the approach, then hold the TCP away from the bolt: no progress.
        for _ in 0..3100 {
            let (t, _) = task.reference(1.0);
            task.advance(1e-3, &Point3::from(t.translation.vector), 1.0);
        }
        assert_eq!(task.phase(), Phase::Wait);
        for _ in 0..20_000 {
            task.advance(1e-3, &Point3::new(0.5, -0.2, 0.35), 1.0);
        }
        assert_eq!(task.phase(), Phase::Wait);
        assert!(TaskCycle::new(TaskCycleParams { wait_s: -1.0, ..params() }, home).is_err());
    }
}
