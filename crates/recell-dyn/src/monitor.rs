//! Digital-twin monitoring (section 3.1): a recorded run is replayed
//! through the model window by window. At the start of each window the
//! model's pose is set to the measured one (its velocities, wheel speeds,
//! controller states and caster angles carry on), the model predicts the
//! window, and the window is flagged when the measured pose at its end
//! leaves the prediction by more than a threshold: slip, a dragging caster
//! or a payload the model does not know all show up this way, while the
//! drift of a long open-loop replay does not accumulate.

use recell_core::planar::wrap_angle;
use serde::Serialize;

use crate::DynError;
use crate::identify::PreparedRun;
use crate::model::{BaseModel, idx};
use crate::sim::Simulator;

/// Settings of the monitor.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorOptions {
    /// Length of a prediction window, s.
    pub window_s: f64,
    /// Position deviation that flags a window, m.
    pub position_threshold_m: f64,
    /// Heading deviation that flags a window, rad.
    pub heading_threshold_rad: f64,
    /// Integration step, s.
    pub dt: f64,
}

impl Default for MonitorOptions {
    fn default() -> Self {
        Self { window_s: 1.0, position_threshold_m: 0.02, heading_threshold_rad: 0.02, dt: 1e-3 }
    }
}

/// One prediction window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Window {
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// Measured minus predicted position at the end, m.
    pub position_error_m: f64,
    /// Measured minus predicted heading at the end, rad.
    pub heading_error_rad: f64,
    /// Whether a threshold was exceeded.
    pub flagged: bool,
}

/// The monitor's findings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonitorReport {
    /// Every window in order.
    pub windows: Vec<Window>,
    /// Times (s) and predicted poses (x, y, ψ) at the measured samples.
    pub predicted: Vec<[f64; 4]>,
}

impl MonitorReport {
    /// The flagged windows.
    pub fn flagged(&self) -> impl Iterator<Item = &Window> {
        self.windows.iter().filter(|w| w.flagged)
    }
}

/// Replays `run` through `model` window by window.
pub fn monitor(model: &BaseModel, run: &PreparedRun, opts: &MonitorOptions) -> Result<MonitorReport, DynError> {
    if !(opts.window_s > 0.0 && opts.dt > 0.0 && opts.window_s >= opts.dt) {
        return Err(DynError::Input(format!(
            "monitor: window {} s must be at least the step {} s",
            opts.window_s, opts.dt
        )));
    }
    let r = &run.run;
    let t0 = r.t[0];
    let mut sim = Simulator::new(model.clone(), model.initial_state(run.start[0], run.start[1], run.start[2]), t0);
    let mut windows = Vec::new();
    let mut predicted = Vec::with_capacity(r.t.len());
    let mut k = 0;
    let mut window_start = t0;
    let end = *r.t.last().expect("non-empty");
    while k < r.t.len() {
        // Re-synchronise the pose at the window start (the first window starts from the run's initial pose).
        if k > 0 {
            sim.state[idx::X] = r.x[k - 1];
            sim.state[idx::Y] = r.y[k - 1];
            sim.state[idx::PSI] = r.phi[k - 1];
        }
        let window_end = (window_start + opts.window_s).min(end);
        let mut last = k;
        while k < r.t.len() && r.t[k] <= window_end + 1e-9 {
            while sim.t < r.t[k] - 1e-12 {
                let h = opts.dt.min(r.t[k] - sim.t);
                sim.step(&run.inputs, h);
            }
            if !sim.state.iter().all(|v| v.is_finite()) {
                return Err(DynError::Diverged { t: sim.t });
            }
            predicted.push([r.t[k], sim.state[idx::X], sim.state[idx::Y], sim.state[idx::PSI]]);
            last = k;
            k += 1;
        }
        let p = predicted.last().expect("pushed");
        let position_error_m = (r.x[last] - p[1]).hypot(r.y[last] - p[2]);
        let heading_error_rad = wrap_angle(r.phi[last] - p[3]);
        windows.push(Window {
            start_s: window_start,
            end_s: r.t[last],
            position_error_m,
            heading_error_rad,
            flagged: position_error_m > opts.position_threshold_m
                || heading_error_rad.abs() > opts.heading_threshold_rad,
        });
        window_start = r.t[last];
        if last + 1 >= r.t.len() {
            break;
        }
    }
    Ok(MonitorReport { windows, predicted })
}
