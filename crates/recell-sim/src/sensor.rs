//! Sensor models: a true value sampled at a fixed rate, corrupted by Gaussian
//! noise, delivered after a latency, sometimes lost (dropout), and declared
//! stale when nothing new has arrived for too long.
//!
//! One [`Sensor`] type serves every measured quantity (a base pose from SLAM, a
//! skeleton joint from a Kinect, a marker pose from a camera, a joint state):
//! the value type only has to say how noise is added to it ([`Noisy`]). The
//! delivery queue is allocated once, in [`Sensor::new`]; [`Sensor::update`]
//! and [`Sensor::latest`] allocate nothing, so a sensor can sit inside a
//! control tick.
//!
//! Timing model. Samples are taken at `t = k / rate_hz` (k = 0, 1, …); a
//! sample taken at `t` becomes visible at `t + latency_s`. Each sample is lost
//! with probability `dropout`. A reading is stale when the newest visible
//! sample was *taken* more than `stale_after_s` ago; a stale or missing reading
//! is `None`, and the consumer must stop.

use std::collections::VecDeque;

use nalgebra::{Point2, Point3, Vector2, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A sensor specification that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SensorError {
    /// A field has a value outside its range (the message names the field,
    /// the value and the range).
    #[error("sensor field {0}")]
    Invalid(#[from] recell_core::limits::OutOfRange),
}

/// Rate, latency, noise and dropout of one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Sampling rate, Hz (> 0).
    pub rate_hz: f64,
    /// Delay from sampling to delivery, s (≥ 0).
    #[serde(default)]
    pub latency_s: f64,
    /// Standard deviation of the additive Gaussian noise on linear components
    /// (metres for positions), ≥ 0.
    #[serde(default)]
    pub noise_std: f64,
    /// Standard deviation of the noise on angular components, rad (≥ 0).
    #[serde(default)]
    pub angle_noise_std_rad: f64,
    /// Probability that a sample is lost, in [0, 1).
    #[serde(default)]
    pub dropout: f64,
    /// Age (since sampling) after which the last reading is stale, s (> 0).
    /// Defaults to five sample periods plus the latency.
    #[serde(default)]
    pub stale_after_s: Option<f64>,
}

impl SensorSpec {
    /// A perfect sensor: sampled at `rate_hz`, no latency, noise or dropout.
    pub fn ideal(rate_hz: f64) -> Self {
        Self { rate_hz, latency_s: 0.0, noise_std: 0.0, angle_noise_std_rad: 0.0, dropout: 0.0, stale_after_s: None }
    }

    /// A Kinect V2 skeleton stream: 30 Hz, about 60 ms end to end, 1 cm of
    /// joint noise, 1 % lost frames (typical figures, not from the dissertation).
    pub fn kinect_skeleton() -> Self {
        Self {
            rate_hz: 30.0,
            latency_s: 0.06,
            noise_std: 0.01,
            angle_noise_std_rad: 0.0,
            dropout: 0.01,
            stale_after_s: None,
        }
    }

    /// A SLAM pose (AMCL on a TIAGo): 20 Hz, 50 ms, 2 cm and 1° of noise.
    pub fn slam_pose() -> Self {
        Self {
            rate_hz: 20.0,
            latency_s: 0.05,
            noise_std: 0.02,
            angle_noise_std_rad: 1f64.to_radians(),
            dropout: 0.0,
            stale_after_s: None,
        }
    }

    /// A camera reading a fiducial marker (RealSense D435 and ArUco, section
    /// 4.4.3): 30 Hz, 40 ms, 0.01 m repeatability as measured in the
    /// dissertation (used as the noise standard deviation), 2 % lost frames.
    pub fn camera_marker() -> Self {
        Self {
            rate_hz: 30.0,
            latency_s: 0.04,
            noise_std: 0.01,
            angle_noise_std_rad: 1f64.to_radians(),
            dropout: 0.02,
            stale_after_s: None,
        }
    }

    /// The age after which a reading is stale, s.
    pub fn stale_after(&self) -> f64 {
        self.stale_after_s.unwrap_or(5.0 / self.rate_hz + self.latency_s)
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), SensorError> {
        use recell_core::limits::{self, Range};
        limits::RATE_HZ.check("rate_hz", self.rate_hz)?;
        // Latency × rate sets the queue of samples in flight.
        Range::closed(0.0, 10.0, "s").check("latency_s", self.latency_s)?;
        limits::LENGTH_OR_ZERO_M.check("noise_std", self.noise_std)?;
        Range::closed(0.0, std::f64::consts::TAU, "rad").check("angle_noise_std_rad", self.angle_noise_std_rad)?;
        Range::closed(0.0, 0.999_999, "").check("dropout", self.dropout)?;
        if let Some(s) = self.stale_after_s {
            limits::DURATION_S.check("stale_after_s", s)?;
        }
        Ok(())
    }
}

/// A value a sensor can measure: it knows how to add Gaussian noise to itself.
pub trait Noisy: Copy {
    /// The value plus independent zero-mean Gaussian noise: `linear_std` on
    /// linear components, `angle_std` on angular ones.
    fn with_noise<R: Rng + ?Sized>(&self, linear_std: f64, angle_std: f64, rng: &mut R) -> Self;
}

fn gauss<R: Rng + ?Sized>(std: f64, rng: &mut R) -> f64 {
    if std == 0.0 {
        return 0.0;
    }
    let z: f64 = rng.sample(StandardNormal);
    std * z
}

impl Noisy for f64 {
    fn with_noise<R: Rng + ?Sized>(&self, linear_std: f64, _: f64, rng: &mut R) -> Self {
        self + gauss(linear_std, rng)
    }
}

impl Noisy for Vector2<f64> {
    fn with_noise<R: Rng + ?Sized>(&self, s: f64, _: f64, rng: &mut R) -> Self {
        Vector2::new(self.x + gauss(s, rng), self.y + gauss(s, rng))
    }
}

impl Noisy for Point2<f64> {
    fn with_noise<R: Rng + ?Sized>(&self, s: f64, a: f64, rng: &mut R) -> Self {
        Point2::from(self.coords.with_noise(s, a, rng))
    }
}

impl Noisy for Vector3<f64> {
    fn with_noise<R: Rng + ?Sized>(&self, s: f64, _: f64, rng: &mut R) -> Self {
        Vector3::new(self.x + gauss(s, rng), self.y + gauss(s, rng), self.z + gauss(s, rng))
    }
}

impl Noisy for Point3<f64> {
    fn with_noise<R: Rng + ?Sized>(&self, s: f64, a: f64, rng: &mut R) -> Self {
        Point3::from(self.coords.with_noise(s, a, rng))
    }
}

impl<T: Noisy, const N: usize> Noisy for [T; N] {
    fn with_noise<R: Rng + ?Sized>(&self, s: f64, a: f64, rng: &mut R) -> Self {
        let mut out = *self;
        for v in out.iter_mut() {
            *v = v.with_noise(s, a, rng);
        }
        out
    }
}

/// One delivered measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading<T> {
    /// The measured (noisy) value.
    pub value: T,
    /// When the sample was taken, s.
    pub sampled_at_s: f64,
}

/// A sensor: samples a true value, queues it for its latency, delivers it.
#[derive(Debug, Clone)]
pub struct Sensor<T> {
    spec: SensorSpec,
    period_s: f64,
    /// Index of the next sample to take.
    next_sample: u64,
    /// When it is due, `next_sample · period_s`, s.
    next_due_s: f64,
    /// [`SensorSpec::stale_after`], s.
    stale_after_s: f64,
    /// Samples taken but not yet delivered (capacity fixed at construction).
    in_flight: VecDeque<Reading<T>>,
    /// When the oldest sample in flight is delivered (`sampled_at_s +
    /// latency_s`), s; infinite when none is.
    next_delivery_s: f64,
    latest: Option<Reading<T>>,
    lost: u64,
}

impl<T: Noisy> Sensor<T> {
    /// A sensor with an empty queue sized for its latency.
    pub fn new(spec: SensorSpec) -> Result<Self, SensorError> {
        spec.validate()?;
        let capacity = (spec.latency_s * spec.rate_hz).ceil() as usize + 2;
        Ok(Self {
            spec,
            period_s: 1.0 / spec.rate_hz,
            next_sample: 0,
            next_due_s: 0.0,
            stale_after_s: spec.stale_after(),
            in_flight: VecDeque::with_capacity(capacity),
            next_delivery_s: f64::INFINITY,
            latest: None,
            lost: 0,
        })
    }

    /// The specification.
    pub fn spec(&self) -> &SensorSpec {
        &self.spec
    }

    /// Advances the sensor to time `now_s` given the true value at `now_s`:
    /// takes every sample due by now (all carry this true value: call
    /// `update` at least as often as the sensor samples) and delivers every
    /// sample whose latency has passed.
    ///
    /// Most calls of a control loop faster than the sensor have nothing to
    /// do; that check is inlined into the caller, the work is not.
    #[inline]
    pub fn update<R: Rng + ?Sized>(&mut self, now_s: f64, truth: &T, rng: &mut R) {
        self.update_with(now_s, || *truth, rng);
    }

    /// [`Sensor::update`] with the true value worked out only when a sample
    /// is due (a skeleton transformed into a camera's frame, say): the
    /// same readings and the same draws from `rng`.
    #[inline]
    pub fn update_with<R: Rng + ?Sized>(&mut self, now_s: f64, truth: impl FnOnce() -> T, rng: &mut R) {
        // Small tolerance so that a sample due at exactly `now` is taken.
        let now = now_s + 1e-9;
        if self.next_due_s <= now {
            self.sample(now_s, &truth(), rng);
        }
        if self.next_delivery_s <= now {
            self.deliver(now_s);
        }
    }

    /// Takes every sample due by `now_s` (the work of [`Sensor::update`]
    /// when one is due).
    fn sample<R: Rng + ?Sized>(&mut self, now_s: f64, truth: &T, rng: &mut R) {
        while self.next_due_s <= now_s + 1e-9 {
            let sampled_at_s = self.next_due_s;
            self.next_sample += 1;
            self.next_due_s = self.next_sample as f64 * self.period_s;
            if self.spec.dropout > 0.0 && rng.random::<f64>() < self.spec.dropout {
                self.lost += 1;
                continue;
            }
            let value = truth.with_noise(self.spec.noise_std, self.spec.angle_noise_std_rad, rng);
            if self.in_flight.len() == self.in_flight.capacity() {
                // Cannot happen when `update` is called at least once per
                // period; deliver the oldest rather than grow the queue.
                self.latest = self.in_flight.pop_front();
            }
            self.in_flight.push_back(Reading { value, sampled_at_s });
        }
        self.next_delivery_s = self.in_flight.front().map_or(f64::INFINITY, |r| r.sampled_at_s + self.spec.latency_s);
    }

    /// Delivers every sample whose latency has passed by `now_s`.
    fn deliver(&mut self, now_s: f64) {
        while let Some(front) = self.in_flight.front() {
            if front.sampled_at_s + self.spec.latency_s <= now_s + 1e-9 {
                self.latest = self.in_flight.pop_front();
            } else {
                break;
            }
        }
        self.next_delivery_s = self.in_flight.front().map_or(f64::INFINITY, |r| r.sampled_at_s + self.spec.latency_s);
    }

    /// The newest delivered reading, or `None` when there is none yet or it
    /// is stale at `now_s`.
    #[inline]
    pub fn latest(&self, now_s: f64) -> Option<Reading<T>> {
        self.latest_ref(now_s).copied()
    }

    /// [`Sensor::latest`] without copying the reading (a whole skeleton,
    /// say, looked at every tick but taken only when it is new).
    #[inline]
    pub fn latest_ref(&self, now_s: f64) -> Option<&Reading<T>> {
        self.latest.as_ref().filter(|r| now_s - r.sampled_at_s <= self.stale_after_s + 1e-9)
    }

    /// How many samples were lost to dropout so far.
    pub fn lost_samples(&self) -> u64 {
        self.lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The lazy truth changes nothing: the same readings, the same draws,
    /// and the truth is worked out only on the ticks that sample.
    #[test]
    fn update_with_reads_and_draws_as_update() {
        let spec = SensorSpec { latency_s: 0.035, dropout: 0.2, noise_std: 0.1, ..SensorSpec::ideal(30.0) };
        let (mut a, mut b) = (Sensor::<f64>::new(spec).unwrap(), Sensor::<f64>::new(spec).unwrap());
        let (mut ra, mut rb) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
        let mut asked = 0;
        for k in 0..1000 {
            let t = k as f64 * 0.01;
            a.update(t, &t.sin(), &mut ra);
            b.update_with(
                t,
                || {
                    asked += 1;
                    t.sin()
                },
                &mut rb,
            );
            assert_eq!(a.latest(t), b.latest(t), "t = {t}");
        }
        assert!(a.latest(9.99).is_some());
        assert_eq!(ra.random::<u64>(), rb.random::<u64>());
        assert_eq!(a.lost_samples(), b.lost_samples());
        assert!(a.lost_samples() > 20);
        // 30 Hz sampled from a 100 Hz loop.
        assert!((295..=305).contains(&asked), "{asked}");
    }

    #[test]
    fn latency_delays_and_rate_holds() {
        let spec = SensorSpec { latency_s: 0.1, ..SensorSpec::ideal(10.0) };
        let mut s = Sensor::<f64>::new(spec).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let dt = 0.01;
        for k in 0..=100 {
            let t = k as f64 * dt;
            s.update(t, &t, &mut rng);
            let r = s.latest(t);
            if t < 0.1 - 1e-9 {
                assert!(r.is_none(), "nothing before the latency, t = {t}");
            } else {
                let r = r.unwrap();
                // The value is the truth when it was sampled, 0.1–0.2 s ago.
                assert!((r.value - r.sampled_at_s).abs() < 1e-12);
                let age = t - r.sampled_at_s;
                assert!((0.1 - 1e-9..0.2 + 1e-9).contains(&age), "age {age} at {t}");
            }
        }
    }

    #[test]
    fn total_dropout_goes_stale_and_noise_has_its_std() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut s = Sensor::<f64>::new(SensorSpec { noise_std: 0.5, ..SensorSpec::ideal(100.0) }).unwrap();
        let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0.0);
        for k in 0..20000 {
            let t = k as f64 * 0.01;
            s.update(t, &2.0, &mut rng);
            let v = s.latest(t).unwrap().value - 2.0;
            sum += v;
            sum2 += v * v;
            n += 1.0;
        }
        let mean = sum / n;
        let std = (sum2 / n - mean * mean).sqrt();
        assert!(mean.abs() < 0.02 && (std - 0.5).abs() < 0.02, "mean {mean} std {std}");

        let spec = SensorSpec { dropout: 0.999_999, ..SensorSpec::ideal(10.0) };
        let mut s = Sensor::<Point2<f64>>::new(spec).unwrap();
        s.update(0.0, &Point2::origin(), &mut rng);
        for k in 1..100 {
            s.update(k as f64 * 0.1, &Point2::origin(), &mut rng);
        }
        assert!(s.latest(10.0).is_none());
        assert!(s.lost_samples() > 90);
    }

    #[test]
    fn bad_specs_are_named() {
        let e = Sensor::<f64>::new(SensorSpec { dropout: 1.0, ..SensorSpec::ideal(30.0) }).unwrap_err();
        assert!(e.to_string().contains("dropout"));
        let e = Sensor::<f64>::new(SensorSpec::ideal(0.0)).unwrap_err();
        assert!(e.to_string().contains("rate_hz"));
        let e = Sensor::<f64>::new(SensorSpec { latency_s: f64::NAN, ..SensorSpec::ideal(30.0) }).unwrap_err();
        assert!(e.to_string().contains("latency_s"));
    }

    #[test]
    fn same_seed_same_readings() {
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut s = Sensor::<[Point3<f64>; 2]>::new(SensorSpec::kinect_skeleton()).unwrap();
            let mut out = Vec::new();
            for k in 0..300 {
                let t = k as f64 / 60.0;
                s.update(t, &[Point3::new(t, 0.0, 1.0); 2], &mut rng);
                out.push(s.latest(t).map(|r| r.value[1].x));
            }
            out
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
