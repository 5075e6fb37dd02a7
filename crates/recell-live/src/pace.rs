//! Holding a simulation to a multiple of real time, so that a viewer can
//! follow it.

use std::time::{Duration, Instant};

use crate::LiveError;

/// Paces a run whose clock runs `rate` times as fast as the wall clock,
/// from its first tick on.
#[derive(Debug, Clone)]
pub struct Pacer {
    rate: f64,
    start: Option<(Instant, f64)>,
}

impl Pacer {
    /// A pacer at `rate` × real time (positive and finite).
    pub fn new(rate: f64) -> Result<Self, LiveError> {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(LiveError::Rate(rate));
        }
        Ok(Self { rate, start: None })
    }

    /// How long to wait at `now` before the tick of the cell's time `t_s`
    /// is due (zero when it is late). The first call sets the start.
    pub fn delay(&mut self, t_s: f64, now: Instant) -> Duration {
        let (start, t0) = *self.start.get_or_insert((now, t_s));
        let due_after_s = ((t_s - t0) / self.rate).max(0.0);
        let due = start + Duration::from_secs_f64(due_after_s.min(1e9));
        due.saturating_duration_since(now)
    }

    /// Sleeps until the tick of `t_s` is due.
    pub fn wait(&mut self, t_s: f64) {
        let d = self.delay(t_s, Instant::now());
        if !d.is_zero() {
            std::thread::sleep(d);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cells_time_maps_to_the_wall_clock_at_the_rate() {
        let mut p = Pacer::new(4.0).unwrap();
        let start = Instant::now();
        assert_eq!(p.delay(10.0, start), Duration::ZERO);
        // 2 s of cell time at 4 × real time are due 0.5 s after the start.
        assert_eq!(p.delay(12.0, start), Duration::from_millis(500));
        assert_eq!(p.delay(12.0, start + Duration::from_millis(200)), Duration::from_millis(300));
        // Late ticks are due at once; earlier times never wait.
        assert_eq!(p.delay(12.0, start + Duration::from_secs(1)), Duration::ZERO);
        assert_eq!(p.delay(9.0, start), Duration::ZERO);
    }

    #[test]
    fn rates_must_be_positive() {
        for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(Pacer::new(r), Err(LiveError::Rate(_))), "{r}");
        }
        assert!(Pacer::new(0.25).is_ok());
    }
}
