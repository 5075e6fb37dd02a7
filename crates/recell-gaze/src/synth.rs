//! A synthetic operator and OpenFace 2.0: the operator traces a rectangle on
//! the bench by fixations joined by saccades (as in the experiments of
//! 4.3.4), looks away between laps, and a model of OpenFace turns the true
//! gaze into rows of a FeatureExtraction CSV at an irregular rate.
//!
//! Noise model (in gaze angle). The 9° of Table 4.1 is OpenFace 2.0's
//! *accuracy* (mean angular error against the true gaze, listed under
//! "Accuracy"; OpenFace 2.0 reports it on MPIIGaze without per-person
//! calibration), not its frame-to-frame precision: most of it is a
//! per-person, per-session offset (OpenFace's author: "absolute gaze is not
//! as accurate as relative gaze, OpenFace is quite good at detecting
//! changes", OpenFace issues #391 and #969). OpenFace estimates each eye's
//! optical axis (eyeball centre to pupil) while a person looks along the
//! visual axis, a few degrees nasal of it (angle kappa) and differently per
//! person. So the defaults draw, once per session:
//!
//! - a per-eye bias of fixed magnitude in a random direction, opposite in
//!   the two eyes (the nasal offsets of the two eyes point opposite ways
//!   in the image); it sets the ~9° per-eye error and cancels in the
//!   binocular mean the mapping uses;
//! - a common bias (both eyes) of about 1°, which shifts the whole gaze
//!   pattern on the bench;
//!
//! and per frame:
//!
//! - a common and a per-eye frame error, **correlated over frames**: OpenFace
//!   applies no temporal smoothing, but it starts each frame's landmark
//!   search from the previous frame's landmarks ("as the algorithm
//!   initializes the detection of the landmarks in new frame based on the
//!   results in the previous frame there will be temporal effects", its
//!   author in OpenFace issue #374; "in subsequent frames the search is
//!   localized around previously detected landmarks", #817), and the gaze
//!   comes from those eye landmarks. We model each part as an
//!   Ornstein–Uhlenbeck process with correlation time
//!   [`NoiseModel::frame_tau_s`] (in seconds, so that a loop that reads only
//!   every tenth row sees it almost white);
//! - blinks: the gaze estimate follows the eyelids down while the eyes
//!   close ("the gaze tends to go down with a wink", OpenFace's author in
//!   #73; "the lines representing the eye gaze … follow the eye lids
//!   downward when the participant is blinking even though in reality the
//!   gaze is staying", #834), on frames OpenFace still reports as tracked;
//!   at the primary-gaze blink rate (8–21 a minute, Doughty, Optom. Vis.
//!   Sci. 78(10):712–725, 2001) and a blink's duration (0.1–0.4 s);
//! - a slow common drift (Ornstein–Uhlenbeck), rare gross outlier frames
//!   (OpenFace #1031: looking down, `gaze_angle_y` "suddenly jumps all the
//!   way up" without a blink flag; #589: one eye's estimate goes wrong),
//!   tracking failures (`success = 0`, values zero as OpenFace writes them),
//!   low-confidence frames and rare NaN gaze.
//!
//! No source we could read gives OpenFace's precision in degrees (RMS
//! sample-to-sample or standard deviation during fixations): the field
//! test of Valtakari et al. 2023 (Behav. Res. Methods,
//! doi:10.3758/s13428-023-02125-1) reports it, but only its abstract and
//! introduction were available to us. So the magnitudes (0.5° per axis on
//! the binocular mean, its 0.1 s correlation time, the blink's 5° drop, the
//! outliers' size and rate) are our model, not measurements; the README's
//! filter comparison varies them.

use std::f64::consts::PI;
use std::io::Write;

use nalgebra::{Point2, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::target::SetupGeometry;

/// Action units OpenFace 2.0 estimates as intensities (`_r`), sorted.
const AU_REGRESSION: [&str; 17] = [
    "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12", "AU14", "AU15", "AU17", "AU20", "AU23",
    "AU25", "AU26", "AU45",
];
/// Action units OpenFace 2.0 classifies as present (`_c`), sorted.
const AU_CLASS: [&str; 18] = [
    "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12", "AU14", "AU15", "AU17", "AU20", "AU23",
    "AU25", "AU26", "AU28", "AU45",
];
/// Eye landmarks per face (28 per eye).
const EYE_LANDMARKS: usize = 56;

/// Errors of the OpenFace model, degrees and fractions of frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// Per-axis std of a frame-to-frame vergence error (+ on eye 0, − on
    /// eye 1), deg; 0 in the defaults (the ~9° is a per-session bias,
    /// [`NoiseModel::eye_bias_deg`]).
    pub vergence_deg: f64,
    /// Magnitude of the per-session bias of each eye, opposite in the two
    /// eyes, in a random direction, deg.
    #[serde(default)]
    pub eye_bias_deg: f64,
    /// Magnitude of the per-session bias common to both eyes, in a random
    /// direction, deg.
    #[serde(default)]
    pub common_bias_deg: f64,
    /// Per-axis std of the frame-to-frame error of each eye on its own, deg.
    #[serde(default)]
    pub eye_frame_deg: f64,
    /// Per-axis std of the common frame-to-frame error, deg.
    pub common_deg: f64,
    /// Per-axis std of the slow common drift, deg.
    pub drift_deg: f64,
    /// Correlation time of the drift, s.
    pub drift_tau_s: f64,
    /// Fraction of frames with a gross common error.
    pub outlier_fraction: f64,
    /// Per-axis std of a gross error, deg.
    pub outlier_deg: f64,
    /// Fraction of frames where tracking fails (`success = 0`).
    pub failure_fraction: f64,
    /// Fraction of frames with a confidence below 0.75.
    pub low_confidence_fraction: f64,
    /// Fraction of frames with NaN gaze values.
    pub nan_fraction: f64,
    /// Correlation time of the common and per-eye frame errors, s (0: a
    /// new error every frame). Their standard deviations are
    /// [`NoiseModel::common_deg`] and [`NoiseModel::eye_frame_deg`].
    #[serde(default)]
    pub frame_tau_s: f64,
    /// Blinks per minute (0: none).
    #[serde(default)]
    pub blink_rate_per_min: f64,
    /// Duration of a blink, s.
    #[serde(default)]
    pub blink_duration_s: f64,
    /// Largest downward error of both eyes' gaze during a blink (a half
    /// sine over the blink), deg.
    #[serde(default)]
    pub blink_drop_deg: f64,
}

impl NoiseModel {
    /// A steadier tracker: the same biases, but frame-to-frame and drift
    /// errors of the binocular mean of about 0.15° per axis, drawn anew
    /// each frame, no outliers and no blink artefacts.
    pub fn steady() -> Self {
        Self {
            common_deg: 0.1,
            eye_frame_deg: 0.15,
            drift_deg: 0.15,
            outlier_fraction: 0.0,
            frame_tau_s: 0.0,
            blink_rate_per_min: 0.0,
            blink_drop_deg: 0.0,
            ..Self::default()
        }
    }

    /// The earlier OpenFace-like model: the default magnitudes, but the
    /// frame error drawn anew each frame (white) and no blink artefacts.
    pub fn white() -> Self {
        Self { frame_tau_s: 0.0, blink_rate_per_min: 0.0, blink_drop_deg: 0.0, ..Self::default() }
    }

    /// These errors with every frame-to-frame part (common, per-eye,
    /// vergence, drift, outlier size, blink drop) scaled by `factor`; the
    /// biases, the correlation times and the rates of bad frames are kept.
    pub fn with_frame_noise_scaled(self, factor: f64) -> Self {
        Self {
            vergence_deg: self.vergence_deg * factor,
            eye_frame_deg: self.eye_frame_deg * factor,
            common_deg: self.common_deg * factor,
            drift_deg: self.drift_deg * factor,
            outlier_deg: self.outlier_deg * factor,
            blink_drop_deg: self.blink_drop_deg * factor,
            ..self
        }
    }

    /// Per-axis RMS change of the binocular mean's frame error (common and
    /// per-eye parts, no drift, outliers or blinks) between two frames
    /// `interval_s` apart, deg: `σ √(2 (1 − e^(−Δt/τ)))`, `σ √2` when white.
    pub fn binocular_frame_s2s_deg(&self, interval_s: f64) -> f64 {
        let rho = if self.frame_tau_s > 0.0 { (-interval_s / self.frame_tau_s).exp() } else { 0.0 };
        self.binocular_frame_deg() * (2.0 * (1.0 - rho)).sqrt()
    }

    /// Per-axis std of the frame-to-frame error of the two eyes' mean
    /// direction (common and per-eye parts, no drift or outliers), deg.
    pub fn binocular_frame_deg(&self) -> f64 {
        (self.common_deg.powi(2) + self.eye_frame_deg.powi(2) / 2.0).sqrt()
    }
}

impl Default for NoiseModel {
    fn default() -> Self {
        Self {
            vergence_deg: 0.0,
            eye_bias_deg: 8.8,
            common_bias_deg: 1.0,
            // 0.35° common and 0.5° per eye: 0.5° per axis on the binocular
            // mean (our assumption: no source gives OpenFace's precision).
            eye_frame_deg: 0.5,
            common_deg: 0.35,
            drift_deg: 0.8,
            drift_tau_s: 3.0,
            outlier_fraction: 0.005,
            outlier_deg: 6.0,
            failure_fraction: 0.02,
            low_confidence_fraction: 0.01,
            nan_fraction: 0.002,
            // Correlated over frames (OpenFace #374, #817); 0.1 s, 2–3
            // frames at 20–30 Hz, is our assumption.
            frame_tau_s: 0.1,
            // The gaze follows the lids down in a blink (#73, #834); rate
            // within the primary-gaze 8–21 a minute (Doughty 2001), duration
            // within 0.1–0.4 s; the 5° drop is our assumption.
            blink_rate_per_min: 12.0,
            blink_duration_s: 0.2,
            blink_drop_deg: 5.0,
        }
    }
}

/// What the synthetic session looks like.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SynthConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Camera, operator and work height.
    pub geometry: SetupGeometry,
    /// OpenFace's frame rate varies uniformly in this range, Hz (20–30).
    pub rate_hz: [f64; 2],
    /// Fixation durations vary uniformly in this range, s.
    pub fixation_s: [f64; 2],
    /// Duration of a saccade, s.
    pub saccade_s: f64,
    /// Bench x range of the rectangle, m.
    pub rectangle_x_m: [f64; 2],
    /// Bench y range of the rectangle, m.
    pub rectangle_y_m: [f64; 2],
    /// Bench point looked at between laps (outside the workspace), m.
    pub away_xy_m: [f64; 2],
    /// Time spent looking away at the start and between laps, s.
    pub away_s: f64,
    /// Fixations of the second lap (after looking away once), 0–8.
    pub second_lap_fixations: usize,
    /// Errors of the OpenFace model.
    pub noise: NoiseModel,
    /// Write `", "` between fields as OpenFace up to 2.0.x did.
    pub spaced_header: bool,
    /// Column groups and artefacts of real files.
    pub artefacts: Artefacts,
    /// The person: when given, the per-session biases are drawn from this
    /// seed instead of `seed`, so that two sessions (a calibration and a
    /// task) can share one person.
    pub person_seed: Option<u64>,
}

/// Which columns are written and which artefacts of real OpenFace files
/// are reproduced.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Artefacts {
    /// Write the pose columns (`-pose`).
    pub pose: bool,
    /// Write the action units (`-aus`): `AU45_r` follows the lids' closure
    /// during a blink (peak 0.5–4 per blink), `AU45_c` is 1 where
    /// `AU45_r ≥ 1`.
    pub aus: bool,
    /// Write the 2D and 3D eye landmarks.
    pub eye_landmarks: bool,
    /// Rows before this time are OpenFace's constant garbage on a lost
    /// face: `success = 0`, confidence 0.00, gaze angles (0.014, 0.195),
    /// `pose_Tz` 28,614,018 mm, s.
    pub garbage_start_s: f64,
    /// Rows in the last this many seconds carry confidence 0.03 and the
    /// last good gaze, stale but plausible, s.
    pub stale_tail_s: f64,
    /// A second person (FaceLandmarkVidMulti, `face_id` 1) in every frame,
    /// written after the operator, looking at a fixed point away from the
    /// bench.
    pub second_face: bool,
}

impl Default for Artefacts {
    /// `-gaze -pose -aus`, no garbage, no stale tail, one face.
    fn default() -> Self {
        Self { pose: true, aus: true, eye_landmarks: true, garbage_start_s: 0.0, stale_tail_s: 0.0, second_face: false }
    }
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            geometry: SetupGeometry::default(),
            rate_hz: [20.0, 30.0],
            fixation_s: [2.0, 4.0],
            saccade_s: 0.06,
            rectangle_x_m: [-0.75, -0.40],
            rectangle_y_m: [-0.25, 0.25],
            away_xy_m: [-1.75, 0.35],
            away_s: 3.0,
            second_lap_fixations: 4,
            noise: NoiseModel::default(),
            spaced_header: false,
            artefacts: Artefacts::default(),
            person_seed: None,
        }
    }
}

impl SynthConfig {
    /// The dissertation-loop scenario: the rows its MATLAB loop processed.
    /// At OpenFace's 20–30 Hz a mean of N samples `T` apart lags by only
    /// `(N − 1) T / 2` = 0.08 s (N = 5) and 0.18 s (N = 10), far from the
    /// 2 s and 3 s that 4.3.4 adds to the raw 1 s; those imply that the
    /// filter saw a new sample only every 0.3–0.5 s. We model 2–3 Hz (our
    /// inference: the text gives no loop rate) and the slow tracing of the
    /// tests (an edge took about 20 s: fixations of 8–12 s).
    pub fn dissertation_loop() -> Self {
        Self { rate_hz: [2.0, 3.0], fixation_s: [8.0, 12.0], away_s: 8.0, ..Self::default() }
    }
}

/// One phase of the operator's script.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Fixation number (0-based), or `None` when looking away.
    pub fixation: Option<usize>,
    /// Start, s (the saccade into the point starts here).
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// Saccade duration at the start, s (0 for the first segment).
    pub saccade_s: f64,
    /// The bench point looked at, base frame, m.
    pub point_xy_m: [f64; 2],
}

/// The true gaze over time: a list of segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Script {
    /// Segments in time order, contiguous.
    pub segments: Vec<Segment>,
}

impl Script {
    /// The operator's plan for `config`: away, one lap of 8 fixations
    /// (corners and edge midpoints), away, part of a second lap.
    pub fn plan(config: &SynthConfig, rng: &mut impl Rng) -> Self {
        let [x0, x1] = config.rectangle_x_m;
        let [y0, y1] = config.rectangle_y_m;
        let (xm, ym) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let lap = [[x0, y0], [xm, y0], [x1, y0], [x1, ym], [x1, y1], [xm, y1], [x0, y1], [x0, ym]];
        let mut points: Vec<Option<[f64; 2]>> = vec![None];
        points.extend(lap.iter().map(|&p| Some(p)));
        points.push(None);
        points.extend(lap.iter().take(config.second_lap_fixations.min(8)).map(|&p| Some(p)));
        let mut segments = Vec::new();
        let mut t = 0.0;
        let mut fixation = 0;
        for (i, p) in points.iter().enumerate() {
            let duration = match p {
                None => config.away_s,
                Some(_) => rng.random_range(config.fixation_s[0]..=config.fixation_s[1]),
            };
            let (index, point) = match p {
                None => (None, config.away_xy_m),
                Some(p) => {
                    fixation += 1;
                    (Some(fixation - 1), *p)
                }
            };
            let saccade_s = if i == 0 { 0.0 } else { config.saccade_s };
            segments.push(Segment { fixation: index, start_s: t, end_s: t + duration, saccade_s, point_xy_m: point });
            t += duration;
        }
        Self { segments }
    }

    /// End of the script, s.
    pub fn duration_s(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.end_s)
    }

    /// Index of the segment holding `t` (clamped to the ends).
    pub fn segment_at(&self, t: f64) -> usize {
        self.segments.partition_point(|s| s.end_s <= t).min(self.segments.len().saturating_sub(1))
    }

    /// The true bench point at `t`: minimum-jerk saccades between points.
    pub fn point_at(&self, t: f64) -> Point2<f64> {
        let i = self.segment_at(t);
        let s = &self.segments[i];
        let to = Point2::from(s.point_xy_m);
        if i == 0 || t >= s.start_s + s.saccade_s {
            return to;
        }
        let from = Point2::from(self.segments[i - 1].point_xy_m);
        let u = ((t - s.start_s) / s.saccade_s).clamp(0.0, 1.0);
        let blend = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
        from + (to - from) * blend
    }
}

/// What the generator wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynthSummary {
    /// Rows written.
    pub rows: u64,
    /// Rows with `success = 0`.
    pub failed_rows: u64,
    /// Duration, s.
    pub duration_s: f64,
    /// Mean angular error of each eye's gaze vector (valid rows), deg.
    pub per_eye_mean_error_deg: f64,
    /// Mean angular error of the two eyes' mean direction, deg.
    pub binocular_mean_error_deg: f64,
    /// The session's per-person offset of each eye's gaze angles (common
    /// and per-eye bias; what a calibration should find), `[eye][axis]`, deg.
    pub eye_offset_deg: [[f64; 2]; 2],
    /// Blinks that started within the session.
    pub blinks: u64,
}

/// OpenFace's gaze angles of a camera-frame direction (its convention: a
/// gaze straight into the camera is (0, 0, −1) and has angles (0, 0)).
pub fn gaze_angles(direction: &Vector3<f64>) -> (f64, f64) {
    (direction.x.atan2(-direction.z), direction.y.atan2(-direction.z))
}

/// The direction with the given OpenFace gaze angles (unit).
pub fn direction_from_angles(angle_x: f64, angle_y: f64) -> Vector3<f64> {
    Vector3::new(angle_x.tan(), angle_y.tan(), -1.0).normalize()
}

fn header(spaced: bool, a: &Artefacts) -> String {
    let mut names: Vec<String> = ["frame", "face_id", "timestamp", "confidence", "success"].map(String::from).to_vec();
    for eye in 0..2 {
        for axis in ["x", "y", "z"] {
            names.push(format!("gaze_{eye}_{axis}"));
        }
    }
    names.push("gaze_angle_x".into());
    names.push("gaze_angle_y".into());
    if a.eye_landmarks {
        for axis in ["x", "y", "X", "Y", "Z"] {
            for k in 0..EYE_LANDMARKS {
                names.push(format!("eye_lmk_{axis}_{k}"));
            }
        }
    }
    if a.pose {
        for n in ["pose_Tx", "pose_Ty", "pose_Tz", "pose_Rx", "pose_Ry", "pose_Rz"] {
            names.push(n.into());
        }
    }
    if a.aus {
        names.extend(AU_REGRESSION.iter().map(|a| format!("{a}_r")));
        names.extend(AU_CLASS.iter().map(|a| format!("{a}_c")));
    }
    names.join(if spaced { ", " } else { "," })
}

/// Writes a synthetic session as FeatureExtraction (`-gaze -pose -aus`)
/// would: the header, then one row per frame. Returns the script (the true
/// gaze) and a summary.
pub fn write_session(config: &SynthConfig, out: &mut impl Write) -> std::io::Result<(Script, SynthSummary)> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let script = Script::plan(config, &mut rng);
    let sep = if config.spaced_header { ", " } else { "," };
    let art = config.artefacts;
    writeln!(out, "{}", header(config.spaced_header, &art))?;
    // AU45's intensity per blink from its own stream, so that the column
    // choice leaves the gaze of a seed unchanged.
    let mut au_rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x0a45_0a45);
    let mut au45_peak = au_rng.random_range(0.5..4.0);
    let mut last_good: Option<Vec<String>> = None;
    let mut blink_count = 0u64;
    let g = &config.geometry;
    let camera_from_base = g.base_from_camera().inverse();
    let eyes = g.eyes_in_base();
    let n = config.noise;
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let deg = PI / 180.0;
    let random_direction = |rng: &mut ChaCha8Rng, magnitude: f64| {
        let phi = rng.random_range(0.0..2.0 * PI);
        [magnitude * phi.cos(), magnitude * phi.sin()]
    };
    let mut eye_bias = random_direction(&mut rng, n.eye_bias_deg);
    let mut common_bias = random_direction(&mut rng, n.common_bias_deg);
    if let Some(person) = config.person_seed {
        let mut person_rng = ChaCha8Rng::seed_from_u64(person);
        eye_bias = random_direction(&mut person_rng, n.eye_bias_deg);
        common_bias = random_direction(&mut person_rng, n.common_bias_deg);
    }
    let mut drift = [0.0f64; 2];
    // Frame errors (common, then per eye), started in their stationary
    // distribution when they are correlated; drawn anew each frame otherwise.
    let mut common_frame = [0.0f64; 2];
    let mut eye_frame = [[0.0f64; 2]; 2];
    if n.frame_tau_s > 0.0 {
        for c in &mut common_frame {
            *c = n.common_deg * unit.sample(&mut rng);
        }
        for e in eye_frame.iter_mut().flatten() {
            *e = n.eye_frame_deg * unit.sample(&mut rng);
        }
    }
    // Blinks in continuous time (a loop that reads a row every 0.4 s still
    // catches one in flight): starts a Poisson process apart, after the
    // previous blink has ended.
    let blink_rate_hz = n.blink_rate_per_min / 60.0;
    let blinks = blink_rate_hz > 0.0 && n.blink_duration_s > 0.0;
    let blink_interval = |rng: &mut ChaCha8Rng| -rng.random_range(f64::EPSILON..1.0f64).ln() / blink_rate_hz;
    let mut blink_start = if blinks { blink_interval(&mut rng) } else { f64::INFINITY };
    let mut t = 0.0;
    let mut frame = 0u64;
    let (mut per_eye_sum, mut per_eye_n, mut bino_sum, mut failed) = (0.0, 0u64, 0.0, 0u64);
    let duration = script.duration_s();
    let mut fields: Vec<String> = Vec::with_capacity(400);
    while t <= duration {
        frame += 1;
        fields.clear();
        // The true gaze: from each eye to the bench point; head sways a little.
        let sway = Vector3::new(0.01 * (0.7 * t).sin(), 0.015 * (0.45 * t).sin(), 0.005 * (0.3 * t).sin());
        let head = eyes + sway;
        let p = script.point_at(t);
        let target = Point3::new(p.x, p.y, 0.0);
        let lateral = camera_from_base.rotation.inverse() * Vector3::x() * 0.032;
        // Eye 0 is the left one in the image: smaller image x.
        let eye_pos = [head - lateral, head + lateral];
        let true_dir: [Vector3<f64>; 2] = eye_pos.map(|e| camera_from_base.rotation * (target - e).normalize());
        // Errors.
        let dt = 1.0 / rng.random_range(config.rate_hz[0]..=config.rate_hz[1]);
        let decay = (-dt / n.drift_tau_s).exp();
        for d in &mut drift {
            *d = *d * decay + n.drift_deg * (1.0 - decay * decay).sqrt() * unit.sample(&mut rng);
        }
        let frame_decay = if n.frame_tau_s > 0.0 { (-dt / n.frame_tau_s).exp() } else { 0.0 };
        let frame_innovation = (1.0 - frame_decay * frame_decay).sqrt();
        let outlier = rng.random_bool(n.outlier_fraction);
        let mut common = [0.0; 2];
        for (k, c) in common.iter_mut().enumerate() {
            common_frame[k] = common_frame[k] * frame_decay + n.common_deg * frame_innovation * unit.sample(&mut rng);
            *c = common_bias[k] + drift[k] + common_frame[k];
            if outlier {
                *c += n.outlier_deg * unit.sample(&mut rng);
            }
        }
        // A blink pulls both eyes' gaze down (+y, down, in the camera frame).
        while blinks && t >= blink_start + n.blink_duration_s {
            blink_count += 1;
            blink_start += n.blink_duration_s + blink_interval(&mut rng);
            au45_peak = au_rng.random_range(0.5..4.0);
        }
        let u = (t - blink_start) / n.blink_duration_s;
        let closure = if blinks && (0.0..1.0).contains(&u) { (PI * u).sin() } else { 0.0 };
        if closure > 0.0 {
            common[1] += n.blink_drop_deg * closure;
        }
        let vergence = [
            eye_bias[0] + n.vergence_deg * unit.sample(&mut rng),
            eye_bias[1] + n.vergence_deg * unit.sample(&mut rng),
        ];
        let mut measured = [Vector3::zeros(); 2];
        for eye in 0..2 {
            let sign = if eye == 0 { 1.0 } else { -1.0 };
            let (ax, ay) = gaze_angles(&true_dir[eye]);
            for e in &mut eye_frame[eye] {
                *e = *e * frame_decay + n.eye_frame_deg * frame_innovation * unit.sample(&mut rng);
            }
            let own = eye_frame[eye];
            measured[eye] = direction_from_angles(
                ax + (common[0] + sign * vergence[0] + own[0]) * deg,
                ay + (common[1] + sign * vergence[1] + own[1]) * deg,
            );
        }
        let failure = rng.random_bool(n.failure_fraction);
        let low_confidence = !failure && rng.random_bool(n.low_confidence_fraction);
        let nan = !failure && rng.random_bool(n.nan_fraction);
        let confidence: f64 = if failure {
            rng.random_range(0.0..0.3)
        } else if low_confidence {
            rng.random_range(0.4..0.7)
        } else {
            rng.random_range(0.93..0.99)
        };
        let head_in_camera = camera_from_base * head;
        if failure {
            failed += 1;
        } else if !nan {
            for eye in 0..2 {
                per_eye_sum += measured[eye].angle(&true_dir[eye]).to_degrees();
            }
            per_eye_n += 2;
            let mean = measured[0] + measured[1];
            let truth_mean = true_dir[0] + true_dir[1];
            bino_sum += mean.angle(&truth_mean).to_degrees();
        }
        let zero = failure;
        fields.push(frame.to_string());
        fields.push("0".into());
        fields.push(format!("{t:.3}"));
        fields.push(format!("{confidence:.2}"));
        fields.push(if failure { "0" } else { "1" }.into());
        for m in &measured {
            for v in m.iter() {
                fields.push(if zero {
                    "0.000000".into()
                } else if nan {
                    "-nan".into()
                } else {
                    format!("{v:.6}")
                });
            }
        }
        let (gx, gy) = gaze_angles(&(measured[0] + measured[1]));
        for v in [gx, gy] {
            fields.push(if zero {
                "0.000".into()
            } else if nan {
                "-nan".into()
            } else {
                format!("{v:.3}")
            });
        }
        // Eye landmarks: 28 per eye on an ellipse about each eye's image
        // position (pinhole fx = fy = 500, 640×480), and in 3D (mm).
        let project = |p: &Point3<f64>| (320.0 + 500.0 * p.x / p.z, 240.0 + 500.0 * p.y / p.z);
        let mut lmk2 = Vec::with_capacity(EYE_LANDMARKS);
        let mut lmk3 = Vec::with_capacity(EYE_LANDMARKS);
        for k in 0..EYE_LANDMARKS {
            let eye = k / 28;
            let phase = 2.0 * PI * (k % 28) as f64 / 28.0;
            let centre = camera_from_base * eye_pos[eye];
            let offset = Vector3::new(0.014 * phase.cos(), 0.006 * phase.sin(), 0.0);
            let p3 = centre + offset;
            lmk2.push(project(&p3));
            lmk3.push(p3.coords * 1000.0);
        }
        let fmt1 = |v: f64| if zero { "0.0".to_string() } else { format!("{v:.1}") };
        if art.eye_landmarks {
            fields.extend(lmk2.iter().map(|l| fmt1(l.0)));
            fields.extend(lmk2.iter().map(|l| fmt1(l.1)));
            for axis in 0..3 {
                fields.extend(lmk3.iter().map(|l| fmt1(l[axis])));
            }
        }
        // Head pose: position (mm) and a rotation facing the work area.
        let look = camera_from_base.rotation * (target - head);
        let (yaw, pitch) = (look.x.atan2(-look.z) * 0.3, look.y.atan2(-look.z) * 0.5);
        if art.pose {
            for v in head_in_camera.coords.iter() {
                fields.push(fmt1(v * 1000.0));
            }
            for v in [pitch, yaw, 0.02 * (0.2 * t).sin()] {
                fields.push(if zero { "0.000".into() } else { format!("{v:.3}") });
            }
        }
        // The AU draws are made whether or not they are written.
        let au45_r = if zero { 0.0 } else { au45_peak * closure };
        let mut aus = Vec::with_capacity(AU_REGRESSION.len() + AU_CLASS.len());
        for name in AU_REGRESSION {
            let v: f64 = if zero { 0.0 } else { rng.random_range(0.0..0.8f64).powi(2) };
            aus.push(format!("{:.2}", if name == "AU45" { au45_r.max(v * 0.3) } else { v }));
        }
        for name in AU_CLASS {
            let v = if !zero && rng.random_bool(0.1) { 1.0 } else { 0.0 };
            let v = if name == "AU45" { f64::from(u8::from(au45_r >= 1.0)) } else { v };
            aus.push(format!("{v:.1}"));
        }
        if art.aus {
            fields.extend(aus);
        }
        if t < art.garbage_start_s {
            garbage_row(&mut fields, &art);
            failed += u64::from(!failure);
        } else if t > duration - art.stale_tail_s {
            // Stale: the last good row's values at confidence 0.03.
            if let Some(good) = &last_good {
                fields[3..].clone_from_slice(&good[3..]);
                fields[3] = "0.03".into();
            }
        } else if !zero && !nan {
            last_good = Some(fields.clone());
        }
        writeln!(out, "{}", fields.join(sep))?;
        if art.second_face {
            // A colleague looking at a fixed point beside the camera.
            let mut other = fields.clone();
            if let Some(good) = &last_good {
                other.clone_from_slice(good);
            }
            other[0] = frame.to_string();
            other[1] = "1".into();
            other[2] = format!("{t:.3}");
            let away = direction_from_angles(0.45, -0.1);
            for (k, v) in [away.x, away.y, away.z, away.x, away.y, away.z].iter().enumerate() {
                other[5 + k] = format!("{v:.6}");
            }
            other[11] = "0.450".into();
            other[12] = "-0.100".into();
            writeln!(out, "{}", other.join(sep))?;
        }
        t += dt;
    }
    let summary = SynthSummary {
        rows: frame,
        failed_rows: failed,
        duration_s: duration,
        per_eye_mean_error_deg: per_eye_sum / per_eye_n.max(1) as f64,
        binocular_mean_error_deg: bino_sum / (per_eye_n / 2).max(1) as f64,
        blinks: blink_count + u64::from(blinks && blink_start <= t),
        eye_offset_deg: [
            [common_bias[0] + eye_bias[0], common_bias[1] + eye_bias[1]],
            [common_bias[0] - eye_bias[0], common_bias[1] - eye_bias[1]],
        ],
    };
    Ok((script, summary))
}

/// Overwrites a row with the constant garbage OpenFace writes on a lost
/// face in some files (seen in a real recording: success 0, confidence
/// 0.00, gaze angles (0.014, 0.195), `pose_Tz` 28,614,018 mm).
fn garbage_row(fields: &mut [String], art: &Artefacts) {
    fields[3] = "0.00".into();
    fields[4] = "0".into();
    let g = direction_from_angles(0.014, 0.195);
    for (k, v) in [g.x, g.y, g.z, g.x, g.y, g.z].iter().enumerate() {
        fields[5 + k] = format!("{v:.6}");
    }
    fields[11] = "0.014".into();
    fields[12] = "0.195".into();
    if art.pose {
        let pose_start = 13 + if art.eye_landmarks { 5 * EYE_LANDMARKS } else { 0 };
        for (k, v) in ["-1843.2", "4411.7", "28614018.0", "0.512", "-0.103", "3.096"].iter().enumerate() {
            fields[pose_start + k] = (*v).into();
        }
    }
}

/// Writes the script as CSV: `fixation,start_s,end_s,saccade_s,x_m,y_m`
/// (`fixation` empty when looking away).
pub fn write_script(script: &Script, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "fixation,start_s,end_s,saccade_s,x_m,y_m")?;
    for s in &script.segments {
        let f = s.fixation.map(|f| f.to_string()).unwrap_or_default();
        writeln!(
            out,
            "{f},{:.6},{:.6},{:.6},{:.6},{:.6}",
            s.start_s, s.end_s, s.saccade_s, s.point_xy_m[0], s.point_xy_m[1]
        )?;
    }
    Ok(())
}

/// Reads a script written by [`write_script`]; errors name the line.
pub fn read_script(text: &str) -> Result<Script, String> {
    let mut segments = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 6 {
            return Err(format!("line {}: expected 6 fields, found {}", i + 1, f.len()));
        }
        let num =
            |k: usize| f[k].parse::<f64>().map_err(|_| format!("line {}: field {} is not a number", i + 1, k + 1));
        let fixation = if f[0].is_empty() {
            None
        } else {
            Some(f[0].parse::<usize>().map_err(|_| format!("line {}: bad fixation index", i + 1))?)
        };
        let s =
            Segment { fixation, start_s: num(1)?, end_s: num(2)?, saccade_s: num(3)?, point_xy_m: [num(4)?, num(5)?] };
        if s.end_s < s.start_s
            || [s.start_s, s.end_s, s.saccade_s, s.point_xy_m[0], s.point_xy_m[1]].iter().any(|v| !v.is_finite())
        {
            return Err(format!("line {}: times or point not finite or out of order", i + 1));
        }
        segments.push(s);
    }
    if segments.is_empty() {
        return Err("no segments".into());
    }
    Ok(Script { segments })
}
