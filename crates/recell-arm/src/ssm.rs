//! Speed and separation monitoring after ISO/TS 15066 (5.5.4): the
//! protective separation distance
//!
//! ```text
//! S_p = S_h + S_r + S_s + C + Z_d + Z_r
//! S_h = v_h (T_r + T_s)     the operator's travel while the robot reacts and stops
//! S_r = v_r T_r             the robot's travel during its reaction time
//! S_s = v_r T_l + v_r²/(2a) the robot's stopping distance (per-robot model)
//! C                         intrusion distance (ISO 13855)
//! Z_d, Z_r                  position uncertainty of the operator's sensing and of the robot
//! ```
//!
//! with `T_s = T_l + v_r/a` the stopping time of a robot that keeps its speed
//! for a latency `T_l` and then decelerates at `a`. `v_h` is the operator's
//! speed towards the robot: measured from the skeleton stream, or the
//! ISO 13855 defaults (1.6 m/s for the body, 2.0 m/s for an arm approach).
//! [`max_robot_speed`] inverts `S_p ≤ separation` for the robot's speed
//! towards the operator.

use serde::{Deserialize, Serialize};

use crate::ArmError;

/// How the operator's speed towards the robot is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum HumanSpeedModel {
    /// Measured from successive skeleton frames (finite differences of the
    /// separation), never less than `min_m_s`.
    Measured {
        /// Floor of the measured speed, m/s.
        min_m_s: f64,
    },
    /// ISO 13855's constants.
    Iso13855 {
        /// Whole-body approach speed, m/s (1.6).
        body_m_s: f64,
        /// Arm and hand approach speed, m/s (2.0).
        arm_m_s: f64,
    },
}

impl HumanSpeedModel {
    /// ISO 13855's 1.6 m/s (body) and 2.0 m/s (arm).
    pub const ISO_13855: Self = Self::Iso13855 { body_m_s: 1.6, arm_m_s: 2.0 };
}

/// The robot's stopping behaviour: it keeps its speed for `latency_s`, then
/// decelerates at `deceleration_m_s2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoppingModel {
    /// Time before braking starts, s.
    pub latency_s: f64,
    /// Braking deceleration of the fastest point, m/s².
    pub deceleration_m_s2: f64,
}

impl StoppingModel {
    /// A model for the FR3: 20 ms before braking (a few 1 kHz cycles) and
    /// 6.5 m/s², half the Cartesian acceleration limit libfranka states for
    /// the arm (13 m/s², `kMaxTranslationalAcceleration`). These are model
    /// values: a real cell uses measured stopping data (ISO 10218-1, Annex B).
    pub const FR3: Self = Self { latency_s: 0.02, deceleration_m_s2: 6.5 };

    /// Stopping time from speed `v` (m/s), s.
    pub fn time_s(&self, v: f64) -> f64 {
        self.latency_s + v.max(0.0) / self.deceleration_m_s2
    }

    /// Stopping distance from speed `v` (m/s), m.
    pub fn distance_m(&self, v: f64) -> f64 {
        let v = v.max(0.0);
        v * self.latency_s + v * v / (2.0 * self.deceleration_m_s2)
    }
}

/// Parameters of the separation monitor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SsmParams {
    /// How the operator's speed is obtained.
    pub human_speed: HumanSpeedModel,
    /// Robot reaction time T_r: sensing latency plus processing, s.
    pub reaction_time_s: f64,
    /// The robot's stopping model.
    pub stopping: StoppingModel,
    /// Intrusion distance C, m (see [`intrusion_distance_iso13855`]).
    pub intrusion_m: f64,
    /// Operator sensing uncertainty Z_d, m.
    pub sensing_uncertainty_m: f64,
    /// Robot position uncertainty Z_r, m.
    pub robot_uncertainty_m: f64,
}

impl Default for SsmParams {
    /// Measured operator speed; T_r = 0.1 s (the 100 ms stale-data limit of
    /// a 30 Hz skeleton stream); the FR3 stopping model; C = 0 (the capsules
    /// already cover the tracked hands); Z_d = 0.032 m (the 2 mm depth error of
    /// the Kinect-to-world calibration of 5.1.1 plus 30 mm for skeleton joint
    /// error, a model value for Kinect V2 tracking); Z_r = 0.0021 m (FR3
    /// repeatability 0.1 mm, Table 5.6, plus the 2 mm hand-eye accuracy of 5.4.2).
    fn default() -> Self {
        Self {
            human_speed: HumanSpeedModel::Measured { min_m_s: 0.0 },
            reaction_time_s: 0.1,
            stopping: StoppingModel::FR3,
            intrusion_m: 0.0,
            sensing_uncertainty_m: 0.032,
            robot_uncertainty_m: 0.0021,
        }
    }
}

impl SsmParams {
    /// Checks that every term is finite and non-negative (deceleration positive).
    pub fn validate(&self) -> Result<(), ArmError> {
        let speeds = match self.human_speed {
            HumanSpeedModel::Measured { min_m_s } => [min_m_s, 0.0],
            HumanSpeedModel::Iso13855 { body_m_s, arm_m_s } => [body_m_s, arm_m_s],
        };
        use recell_core::limits::{self, Range};
        let check = |what: &str, r: Range, v: f64| {
            r.check(what, v).map(|_| ()).map_err(|e| ArmError::Config(format!("SSM {e}")))
        };
        check("human speed", limits::SPEED_OR_ZERO_M_S, speeds[0])?;
        check("human arm speed", limits::SPEED_OR_ZERO_M_S, speeds[1])?;
        check("reaction_time_s", Range::closed(0.0, 60.0, "s"), self.reaction_time_s)?;
        check("stopping latency_s", Range::closed(0.0, 60.0, "s"), self.stopping.latency_s)?;
        check("intrusion_m", limits::LENGTH_OR_ZERO_M, self.intrusion_m)?;
        check("sensing_uncertainty_m", limits::LENGTH_OR_ZERO_M, self.sensing_uncertainty_m)?;
        check("robot_uncertainty_m", limits::LENGTH_OR_ZERO_M, self.robot_uncertainty_m)?;
        check("deceleration_m_s2", limits::ACCEL_M_S2, self.stopping.deceleration_m_s2)?;
        Ok(())
    }

    /// The operator speed to use: measured (with its floor) or ISO 13855's
    /// constant for the body part that is closest.
    pub fn human_speed_m_s(&self, measured_m_s: f64, closest_is_arm: bool) -> f64 {
        match self.human_speed {
            HumanSpeedModel::Measured { min_m_s } => measured_m_s.max(min_m_s),
            HumanSpeedModel::Iso13855 { body_m_s, arm_m_s } => {
                if closest_is_arm {
                    arm_m_s
                } else {
                    body_m_s
                }
            }
        }
    }
}

/// ISO 13855's intrusion distance for a protective device of detection
/// capability `d` (m): `8 (d − 14 mm)` up to 40 mm (finger/hand detection),
/// 0.85 m above (the reach of an arm over the detection zone).
pub fn intrusion_distance_iso13855(detection_capability_m: f64) -> f64 {
    if detection_capability_m <= 0.040 { (8.0 * (detection_capability_m - 0.014)).max(0.0) } else { 0.85 }
}

/// Every term of the protective separation distance, m (speeds in m/s, times in s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SeparationTerms {
    /// Operator speed towards the robot used, v_h.
    pub human_speed_m_s: f64,
    /// Robot speed towards the operator, v_r.
    pub robot_speed_m_s: f64,
    /// Reaction time T_r.
    pub reaction_time_s: f64,
    /// Stopping time T_s.
    pub stopping_time_s: f64,
    /// S_h = v_h (T_r + T_s).
    pub human_m: f64,
    /// S_r = v_r T_r.
    pub robot_reaction_m: f64,
    /// S_s, the stopping distance.
    pub robot_stopping_m: f64,
    /// C.
    pub intrusion_m: f64,
    /// Z_d.
    pub sensing_uncertainty_m: f64,
    /// Z_r.
    pub robot_uncertainty_m: f64,
    /// S_p, the sum.
    pub protective_m: f64,
}

/// The protective separation distance for operator speed `v_h` and robot
/// speed `v_r` (both towards each other, m/s; negative values count as 0).
pub fn protective_separation(p: &SsmParams, v_h: f64, v_r: f64) -> SeparationTerms {
    let (v_h, v_r) = (v_h.max(0.0), v_r.max(0.0));
    let t_s = p.stopping.time_s(v_r);
    let human_m = v_h * (p.reaction_time_s + t_s);
    let robot_reaction_m = v_r * p.reaction_time_s;
    let robot_stopping_m = p.stopping.distance_m(v_r);
    let protective_m =
        human_m + robot_reaction_m + robot_stopping_m + p.intrusion_m + p.sensing_uncertainty_m + p.robot_uncertainty_m;
    SeparationTerms {
        human_speed_m_s: v_h,
        robot_speed_m_s: v_r,
        reaction_time_s: p.reaction_time_s,
        stopping_time_s: t_s,
        human_m,
        robot_reaction_m,
        robot_stopping_m,
        intrusion_m: p.intrusion_m,
        sensing_uncertainty_m: p.sensing_uncertainty_m,
        robot_uncertainty_m: p.robot_uncertainty_m,
        protective_m,
    }
}

/// The largest robot speed towards the operator (m/s) for which
/// `S_p(v_h, v_r) ≤ separation`, or `None` when even a standing robot is too
/// close. `S_p` is quadratic in `v_r`:
/// `v_r²/(2a) + v_r (v_h/a + T_r + T_l) + v_h (T_r + T_l) + C + Z_d + Z_r − separation = 0`.
pub fn max_robot_speed(p: &SsmParams, v_h: f64, separation_m: f64) -> Option<f64> {
    let v_h = v_h.max(0.0);
    let a = p.stopping.deceleration_m_s2;
    let t = p.reaction_time_s + p.stopping.latency_s;
    let qa = 1.0 / (2.0 * a);
    let qb = v_h / a + t;
    let qc = v_h * t + p.intrusion_m + p.sensing_uncertainty_m + p.robot_uncertainty_m - separation_m;
    if qc.is_nan() || qc > 0.0 {
        return None;
    }
    Some((-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A worked example by hand. Operator arm approaching at the ISO 13855
    /// arm speed v_h = 2.0 m/s; robot moving towards it at v_r = 0.5 m/s;
    /// T_r = 0.1 s; stopping: latency 0.02 s, deceleration 6.5 m/s²;
    /// C = 0.128 m (detection capability 30 mm); Z_d = 0.032 m, Z_r = 0.0021 m.
    #[test]
    fn worked_example_by_hand() {
        let p = SsmParams {
            human_speed: HumanSpeedModel::ISO_13855,
            reaction_time_s: 0.1,
            stopping: StoppingModel { latency_s: 0.02, deceleration_m_s2: 6.5 },
            intrusion_m: intrusion_distance_iso13855(0.030),
            sensing_uncertainty_m: 0.032,
            robot_uncertainty_m: 0.0021,
        };
        // C = 8 (30 − 14) mm = 128 mm.
        assert!((p.intrusion_m - 0.128).abs() < 1e-12);
        let v_h = p.human_speed_m_s(0.0, true);
        assert_eq!(v_h, 2.0);
        let t = protective_separation(&p, v_h, 0.5);
        // T_s = 0.02 + 0.5 / 6.5 = 0.02 + 0.0769231 = 0.0969231 s.
        assert!((t.stopping_time_s - 0.096_923_076_9).abs() < 1e-9);
        // S_h = 2.0 × (0.1 + 0.0969231) = 0.3938462 m.
        assert!((t.human_m - 0.393_846_153_8).abs() < 1e-9);
        // S_r = 0.5 × 0.1 = 0.05 m.
        assert!((t.robot_reaction_m - 0.05).abs() < 1e-12);
        // S_s = 0.5 × 0.02 + 0.25 / 13 = 0.01 + 0.0192308 = 0.0292308 m.
        assert!((t.robot_stopping_m - 0.029_230_769_2).abs() < 1e-9);
        // S_p = 0.3938462 + 0.05 + 0.0292308 + 0.128 + 0.032 + 0.0021 = 0.6351769 m.
        assert!((t.protective_m - 0.635_176_923_1).abs() < 1e-9, "{}", t.protective_m);
        // Inverse: at exactly that separation the allowed speed is 0.5 m/s.
        let v = max_robot_speed(&p, v_h, t.protective_m).unwrap();
        assert!((v - 0.5).abs() < 1e-9, "{v}");
        // A standing robot needs S_h(T_s = 0.02) + C + Z_d + Z_r
        // = 2.0 × 0.12 + 0.128 + 0.032 + 0.0021 = 0.4021 m.
        let still = protective_separation(&p, v_h, 0.0);
        assert!((still.protective_m - 0.4021).abs() < 1e-12);
        assert!(max_robot_speed(&p, v_h, 0.40).is_none());
        assert!(max_robot_speed(&p, v_h, 0.4022).unwrap() < 1e-3);
        // The body speed is used when the closest part is not an arm.
        assert_eq!(p.human_speed_m_s(0.0, false), 1.6);
        // Over 40 mm the intrusion distance is ISO 13855's 850 mm.
        assert_eq!(intrusion_distance_iso13855(0.07), 0.85);
    }

    #[test]
    fn allowed_speed_grows_with_separation_and_shrinks_with_operator_speed() {
        let p = SsmParams::default();
        let mut last = 0.0;
        for k in 1..50 {
            let v = max_robot_speed(&p, 0.5, 0.2 + 0.02 * k as f64).unwrap_or(0.0);
            assert!(v >= last);
            let back = protective_separation(&p, 0.5, v);
            if v > 0.0 {
                assert!((back.protective_m - (0.2 + 0.02 * k as f64)).abs() < 1e-9);
            }
            last = v;
        }
        assert!(max_robot_speed(&p, 1.5, 0.8).unwrap() < max_robot_speed(&p, 0.2, 0.8).unwrap());
        let bad = SsmParams { reaction_time_s: f64::NAN, ..p };
        assert!(bad.validate().is_err());
    }
}
