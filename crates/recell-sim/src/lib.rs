//! The recell simulator: a deterministic fixed-step world with mobile bases,
//! arms, people and sensor models, the dissertation's experiments as bundled
//! scenarios, their metrics, and Monte Carlo sweeps.
#![warn(missing_docs)]

pub mod arm;
pub mod sensor;

pub use sensor::{Noisy, Reading, Sensor, SensorError, SensorSpec};
pub mod base;
pub mod camera;
pub mod people;
pub mod scenario;
pub mod sweep;
pub mod world;

pub use scenario::{Scenario, ScenarioError, Source};
pub use world::{RunMetrics, RunOptions, RunResult, World};
