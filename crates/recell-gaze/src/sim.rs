//! A simulated UR5: joint velocity commands integrated at the control rate,
//! with the joint speed and position limits of the chain.

use recell_kin::Chain;

use crate::controller::DOF;

/// Joint state of the simulated arm and its limits.
#[derive(Debug, Clone)]
pub struct SimUr5 {
    q: [f64; DOF],
    lower: [f64; DOF],
    upper: [f64; DOF],
    speed: [f64; DOF],
    limit_hits: u64,
}

impl SimUr5 {
    /// An arm of `chain` (6 free joints) at `q`, clamped into the limits.
    pub fn new(chain: &Chain, q: [f64; DOF]) -> Self {
        let mut lower = [f64::NEG_INFINITY; DOF];
        let mut upper = [f64::INFINITY; DOF];
        let mut speed = [f64::INFINITY; DOF];
        for (i, l) in chain.free_limits().take(DOF).enumerate() {
            lower[i] = l.lower;
            upper[i] = l.upper;
            speed[i] = l.velocity;
        }
        let mut sim = Self { q, lower, upper, speed, limit_hits: 0 };
        for i in 0..DOF {
            sim.q[i] = sim.q[i].clamp(lower[i], upper[i]);
        }
        sim
    }

    /// Measured joint positions, rad.
    pub fn q(&self) -> &[f64; DOF] {
        &self.q
    }

    /// How many times a command was clipped by a speed or position limit.
    pub fn limit_hits(&self) -> u64 {
        self.limit_hits
    }

    /// Applies `qdot` for `dt` seconds (explicit Euler, as the UR's `speedj`
    /// integrates). Non-finite commands count as zero.
    // Per-joint arrays are indexed in parallel.
    #[allow(clippy::needless_range_loop)]
    pub fn step(&mut self, qdot: &[f64; DOF], dt: f64) {
        for i in 0..DOF {
            let command = if qdot[i].is_finite() { qdot[i] } else { 0.0 };
            let v = command.clamp(-self.speed[i], self.speed[i]);
            let next = self.q[i] + v * dt;
            let clamped = next.clamp(self.lower[i], self.upper[i]);
            if v != command || clamped != next {
                self.limit_hits += 1;
            }
            self.q[i] = clamped;
        }
    }
}
