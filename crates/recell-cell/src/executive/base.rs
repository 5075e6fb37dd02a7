//! The base's side of the robot agent: the operator as the base sees it,
//! the pose stream's and the base's watchdogs, and the drive to a station.

use nalgebra::{Point2, Vector2};
use recell_core::skeleton::OperatorCapsules;
use recell_nav::field::{Field, Goal, Repulsor};
use recell_nav::{Pose2, Workbench, WorkbenchParams};

use super::{Perception, RobotAgent, RobotPhase};
use crate::types::EventKind;

/// The base's response to its commands is checked over this window, s.
const UNRESPONSIVE_S: f64 = 2.0;
/// Commanded travel and turn over the window above which motion must be seen, m and rad.
const UNRESPONSIVE_MIN_M: f64 = 0.05;
const UNRESPONSIVE_MIN_RAD: f64 = 0.3;
/// Station reached when closer than this, m, and turned within this, rad.
const AT_STATION_M: f64 = 0.06;
const AT_STATION_RAD: f64 = 0.05;
/// Center of the operator as the base sees it: the torso capsule's midpoint.
pub(super) fn operator_center(op: &OperatorCapsules) -> Option<Point2<f64>> {
    let k = recell_core::skeleton::Limb::Torso as usize;
    if !op.valid[k] {
        return None;
    }
    let c = &op.capsules[k];
    let m = nalgebra::center(&c.a, &c.b);
    Some(Point2::new(m.x, m.y))
}

/// Horizontal distance from the base footprint (a disc) to the operator's
/// capsules, m (∞ without an operator).
pub fn base_operator_distance(pose: &Pose2, radius_m: f64, op: &OperatorCapsules) -> f64 {
    let mut best = f64::INFINITY;
    for (c, v) in op.capsules.iter().zip(op.valid.iter()) {
        if !*v {
            continue;
        }
        let a = Vector2::new(c.a.x, c.a.y);
        let b = Vector2::new(c.b.x, c.b.y);
        let p = pose.position.coords;
        let ab = b - a;
        let t = if ab.norm_squared() > 1e-12 { ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
        let d = (p - (a + ab * t)).norm() - radius_m - c.radius_a.max(c.radius_b);
        best = best.min(d);
    }
    best
}

impl RobotAgent {
    pub(super) fn track_operator(&mut self, op: &OperatorCapsules) {
        if op.time_s > self.state.last_operator_time_s {
            if let Some(c) = operator_center(op) {
                if let Some(prev) = self.state.last_operator_center {
                    let dt = op.time_s - self.state.last_operator_time_s;
                    if dt > 1e-6 && dt < 0.5 {
                        let v = (c - prev).norm() / dt;
                        self.state.operator_speed_m_s = 0.7 * self.state.operator_speed_m_s + 0.3 * v;
                    }
                }
                self.state.last_operator_center = Some(c);
            }
            self.state.last_operator_time_s = op.time_s;
        }
    }

    /// Checks the pose stream for jumps and the base for not following its
    /// commands. Returns whether the base may move.
    pub(super) fn base_may_move(&mut self, p: &Perception, now_s: f64, dt: f64) -> bool {
        let Some(pose) = p.base_pose else {
            self.state.last_pose = None;
            return false;
        };
        if let Some((t0, before)) = self.state.last_pose {
            let elapsed = (now_s - t0).max(dt);
            let moved = (pose.position - before.position).norm();
            let possible = self.config.v_max_m_s * elapsed + 0.05;
            if moved > possible.max(self.config.pose_jump_m) {
                self.state.jump_hold_until_s = now_s + self.config.pose_jump_hold_s;
                self.event(
                    now_s,
                    EventKind::PoseJump { moved_m: moved, elapsed_s: elapsed, hold_s: self.config.pose_jump_hold_s },
                    self.current_task(),
                );
                // A new drive plan from the new pose.
                if let RobotPhase::Drive { .. } = self.state.phase {
                    self.state.nav = None;
                }
            }
        }
        // Not following commands: over UNRESPONSIVE_S of commanded motion the
        // pose moved less than a quarter of what was commanded.
        let cmd = self.state.last_base_cmd;
        if cmd.v_m_s.abs() > 1e-3 || cmd.omega_rad_s.abs() > 1e-3 {
            let w = self.state.watch.get_or_insert((now_s, pose, 0.0, 0.0));
            w.2 += cmd.v_m_s * dt;
            w.3 += cmd.omega_rad_s * dt;
            if now_s - w.0 >= UNRESPONSIVE_S {
                let (_, start, lin, ang) = *w;
                let moved = (pose.position - start.position).norm();
                let turned = recell_nav::control::wrap_angle(pose.heading_rad - start.heading_rad);
                let stuck = (lin.abs() > UNRESPONSIVE_MIN_M && moved < 0.25 * lin.abs())
                    || (ang.abs() > UNRESPONSIVE_MIN_RAD && (turned * ang.signum()) < 0.25 * ang.abs());
                if stuck && !self.state.unresponsive {
                    self.state.unresponsive = true;
                    self.event(
                        now_s,
                        EventKind::BaseUnresponsive {
                            commanded_m: lin,
                            commanded_rad: ang,
                            moved_m: moved,
                            turned_rad: turned,
                        },
                        self.current_task(),
                    );
                } else if !stuck && self.state.unresponsive {
                    self.state.unresponsive = false;
                    self.event(now_s, EventKind::BaseResponding, self.current_task());
                }
                self.state.watch = Some((now_s, pose, 0.0, 0.0));
            }
        } else {
            self.state.watch = None;
        }
        self.state.last_pose = Some((now_s, pose));
        now_s >= self.state.jump_hold_until_s
    }

    pub(super) fn start_drive(&mut self, task: usize, pose: &Pose2) -> bool {
        let Some(station) = self.config.stations[self.config.task_zone[task]] else { return false };
        let heading_err = recell_nav::control::wrap_angle(station.heading_rad - pose.heading_rad).abs();
        if (station.position - pose.position).norm() < AT_STATION_M && heading_err < AT_STATION_RAD {
            return false;
        }
        let mut field = Field::new(Goal { position: station.position, sigma: self.config.goal_sigma });
        field.tables.push(self.config.table);
        field.repulsors.push(Repulsor {
            center: Point2::new(1e6, 1e6),
            beta: self.config.operator_beta,
            gamma: self.config.operator_gamma,
        });
        // Eq. 4.19's speed profile alone orbits a goal that lies inside the
        // turning radius v₀/ω_max (a station next to the start): the speed
        // is scaled by the alignment with the field's direction, so the base
        // turns before it drives.
        let params = WorkbenchParams {
            goal_heading_rad: Some(station.heading_rad),
            align_speed: true,
            ..WorkbenchParams::default()
        };
        self.state.nav = Some(Workbench::new(self.config.tracker, field, params));
        true
    }
}
