//! `recell gaze follow|calibrate|simulate`: the gaze-following UR5 of
//! section 4.3 on the simulated arm, from an OpenFace 2.0 CSV (a finished
//! file, a file OpenFace is still writing, or standard input); the
//! per-person calibration from fixations on known bench points; and the
//! synthetic OpenFace generator.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use recell_gaze::eval::{
    FollowLoop, Metrics, RunConfig, TargetMapping, Tick, Trace, evaluate, run_replay_with_mapping,
};
use recell_gaze::synth::{Script, SynthConfig, read_script, write_script, write_session};
use recell_gaze::{
    BlinkConfig, BlinkCounts, BlinkSource, CalibrationPoint, EyeOffsets, FaceChoice, FilterSpec, FixationConfig,
    GazeCalibration, GazeFollower, LinearAngleMapping, ReadResult, ReaderConfig, SetupGeometry, SkipCounts, TailReader,
    calibrate, read_all,
};
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_kin::Chain;
use serde_json::json;

use crate::output::{Output, bad_input};

/// Gaze subcommands.
#[derive(Debug, Subcommand)]
pub enum GazeCommand {
    /// Drive the simulated UR5 from an OpenFace CSV and report lag, jitter and tracking.
    Follow(FollowArgs),
    /// Fit a per-person calibration from fixations on K ≥ 5 known bench points.
    Calibrate(CalibrateArgs),
    /// Write a synthetic OpenFace 2.0 CSV of an operator tracing a rectangle.
    Simulate(SimulateArgs),
}

/// Arguments of `recell gaze follow`.
#[derive(Debug, Args)]
pub struct FollowArgs {
    /// OpenFace FeatureExtraction CSV; `-` reads standard input.
    #[arg(long)]
    pub openface: PathBuf,
    /// Follow the file while OpenFace writes it (wait for it, read new rows,
    /// control in real time at 125 Hz).
    #[arg(long)]
    pub live: bool,
    /// Filter: none, mean:N, one-euro:MIN_CUTOFF,BETA (derivative cutoff
    /// 1 Hz), one-euro:MIN_CUTOFF,BETA,D_CUTOFF or saccade-reset:K,L[,W].
    #[arg(long, default_value = "none")]
    pub filter: String,
    /// Gaze to target: `plane` (the gaze ray on the bench, 4.3.4) or
    /// `angle` (position linear in gaze_angle_x/y, the sphere test of 4.3.2).
    #[arg(long, value_enum, default_value = "plane")]
    pub mapping: MappingKind,
    /// Angle mapping from a TOML file: `origin_xy = [x, y]`,
    /// `gains_m_per_rad = [[xx, xy], [yx, yy]]` (rows base x, y; columns
    /// gaze_angle_x, gaze_angle_y), `tcp_z`. Default: the set-up's
    /// calibration about the rectangle's centre.
    #[arg(long)]
    pub angle_config: Option<PathBuf>,
    /// Angle mapping gains XX,XY,YX,YY in m/rad (override the config).
    #[arg(long)]
    pub angle_gains: Option<String>,
    /// Angle mapping origin X,Y in m (override the config).
    #[arg(long)]
    pub angle_origin: Option<String>,
    /// The true gaze (script CSV from `gaze simulate`); default: FILE's
    /// `.truth.csv` sibling when it exists.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Stop the arm when no valid sample came for this long, s.
    #[arg(long, default_value_t = 1.0)]
    pub stale_after: f64,
    /// Live mode: end after this long without new rows, s.
    #[arg(long, default_value_t = 5.0)]
    pub idle_timeout: f64,
    /// Rows with a lower tracker confidence are skipped.
    #[arg(long, default_value_t = 0.75)]
    pub min_confidence: f64,
    /// Follow this face_id (FaceLandmarkVidMulti); default: the face of the
    /// first row that passes the success and confidence gates.
    #[arg(long)]
    pub face_id: Option<u32>,
    /// Blink removal: auto (AU45 when the file has it, else the gaze's
    /// downward excursion), au45, gaze or off.
    #[arg(long, value_enum, default_value = "auto")]
    pub blinks: BlinkArg,
    /// Follow fixations (an I-DT classifier between the filter and the arm:
    /// the target is the current fixation's centroid) or every filtered sample.
    #[arg(long, value_enum, default_value = "on")]
    pub fixations: FixationArg,
    /// A calibration written by `recell gaze calibrate` (its angle mapping
    /// with --mapping angle, its eye offsets with --mapping plane).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Folder for the plots (figs. 4.12–4.17) and the trace CSV.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The fixation classifier on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FixationArg {
    /// The arm follows fixations (`FixationConfig::default()`).
    On,
    /// The arm follows every filtered sample.
    Off,
}

/// Blink removal on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BlinkArg {
    /// AU45 when present, else the gaze.
    Auto,
    /// AU45 only.
    Au45,
    /// The gaze's downward excursion only.
    Gaze,
    /// None.
    Off,
}

impl From<BlinkArg> for BlinkSource {
    fn from(b: BlinkArg) -> Self {
        match b {
            BlinkArg::Auto => Self::Auto,
            BlinkArg::Au45 => Self::ActionUnit,
            BlinkArg::Gaze => Self::Gaze,
            BlinkArg::Off => Self::Off,
        }
    }
}

/// Arguments of `recell gaze calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// OpenFace CSV of the calibration session.
    #[arg(long)]
    pub openface: PathBuf,
    /// The fixations: CSV `fixation,start_s,end_s,saccade_s,x_m,y_m` (the
    /// script format `gaze simulate` writes as `.truth.csv`; rows with an
    /// empty fixation are ignored), times on the OpenFace clock, points on
    /// the bench in the robot base frame.
    #[arg(long)]
    pub points: PathBuf,
    /// Samples this long after each saccade's end are left out, s.
    #[arg(long, default_value_t = 0.3)]
    pub settle: f64,
    /// Rows with a lower tracker confidence are skipped.
    #[arg(long, default_value_t = 0.75)]
    pub min_confidence: f64,
    /// Follow this face_id; default: the first confidently tracked face.
    #[arg(long)]
    pub face_id: Option<u32>,
    /// The TOML to write (read by `gaze follow --calibration`).
    #[arg(long)]
    pub out: PathBuf,
}

/// How a sample becomes a target point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MappingKind {
    /// The gaze ray intersected with the work plane.
    Plane,
    /// Position linear in the gaze angles.
    Angle,
}

/// The bench point the default angle mapping is calibrated about (the
/// synthetic operator's rectangle centre), m.
const ANGLE_CALIBRATION_CENTRE_XY: [f64; 2] = [-0.575, 0.0];

fn parse_floats<const N: usize>(text: &str, flag: &str) -> anyhow::Result<[f64; N]> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad_input(format!("{flag}: `{text}` is not {N} comma-separated numbers")))?;
    let array: [f64; N] = values
        .try_into()
        .map_err(|v: Vec<f64>| bad_input(format!("{flag}: expected {N} numbers, found {}", v.len())))?;
    if array.iter().any(|v| !v.is_finite()) {
        return Err(bad_input(format!("{flag}: values must be finite")));
    }
    Ok(array)
}

/// The target mapping the flags ask for.
pub(crate) fn target_mapping(
    kind: MappingKind,
    config_file: Option<&Path>,
    gains: Option<&str>,
    origin: Option<&str>,
    run: &RunConfig,
) -> anyhow::Result<TargetMapping> {
    if kind == MappingKind::Plane {
        if config_file.is_some() || gains.is_some() || origin.is_some() {
            return Err(bad_input("--angle-config, --angle-gains and --angle-origin need --mapping angle"));
        }
        return Ok(TargetMapping::Ray(run.mapping));
    }
    let mut mapping = match config_file {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
            toml::from_str::<LinearAngleMapping>(&text).map_err(|e| bad_input(format!("{}: {e}", path.display())))?
        }
        None => SetupGeometry::default().angle_mapping(ANGLE_CALIBRATION_CENTRE_XY),
    };
    if let Some(g) = gains {
        let [xx, xy, yx, yy] = parse_floats::<4>(g, "--angle-gains")?;
        mapping.gains_m_per_rad = [[xx, xy], [yx, yy]];
    }
    if let Some(o) = origin {
        mapping.origin_xy = parse_floats::<2>(o, "--angle-origin")?;
    }
    mapping.validate().map_err(|e| {
        bad_input(format!("{}: {e}", config_file.map_or("angle mapping".into(), |p| p.display().to_string())))
    })?;
    Ok(TargetMapping::Angle(mapping))
}

/// Which synthetic session.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Scenario {
    /// OpenFace's own irregular 20–30 Hz, fixations of 2–4 s.
    Openface,
    /// The rows the dissertation's MATLAB loop processed: 2–3 Hz, fixations of 8–12 s.
    Dissertation,
}

/// Arguments of `recell gaze simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The CSV to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the session.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rate and pace of the session.
    #[arg(long, value_enum, default_value = "openface")]
    pub scenario: Scenario,
    /// Separate fields by ", " as OpenFace up to 2.0.x did.
    #[arg(long)]
    pub spaced: bool,
}

/// The UR5 CB3 with the RG2 of the gaze experiments.
pub(crate) fn ur5_rg2() -> Chain {
    recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool())
}

/// The scenario's session parameters.
pub fn scenario_config(scenario: Scenario, seed: u64) -> SynthConfig {
    let base = match scenario {
        Scenario::Openface => SynthConfig::default(),
        Scenario::Dissertation => SynthConfig::dissertation_loop(),
    };
    SynthConfig { seed, ..base }
}

/// Runs a gaze subcommand.
pub fn run(command: GazeCommand, out: &Output) -> anyhow::Result<()> {
    match command {
        GazeCommand::Follow(args) => follow(args, out),
        GazeCommand::Calibrate(args) => calibrate_command(args, out),
        GazeCommand::Simulate(args) => simulate(args, out),
    }
}

fn truth_path_for(csv: &Path) -> PathBuf {
    csv.with_extension("truth.csv")
}

fn simulate(args: SimulateArgs, out: &Output) -> anyhow::Result<()> {
    let config = SynthConfig { spaced_header: args.spaced, ..scenario_config(args.scenario, args.seed) };
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    let file = File::create(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut writer = BufWriter::new(file);
    let (script, summary) =
        write_session(&config, &mut writer).with_context(|| format!("writing {}", args.out.display()))?;
    writer.flush().with_context(|| format!("writing {}", args.out.display()))?;
    let truth = truth_path_for(&args.out);
    let mut truth_file = BufWriter::new(File::create(&truth).with_context(|| format!("creating {}", truth.display()))?);
    write_script(&script, &mut truth_file)
        .and_then(|_| truth_file.flush())
        .with_context(|| format!("writing {}", truth.display()))?;
    let fixations = script.segments.iter().filter(|s| s.fixation.is_some()).count();
    let doc = json!({
        "csv": args.out.display().to_string(),
        "truth": truth.display().to_string(),
        "seed": args.seed,
        "scenario": format!("{:?}", args.scenario).to_lowercase(),
        "rows": summary.rows,
        "failed_rows": summary.failed_rows,
        "duration_s": summary.duration_s,
        "fixations": fixations,
        "per_eye_mean_error_deg": summary.per_eye_mean_error_deg,
        "binocular_mean_error_deg": summary.binocular_mean_error_deg,
    });
    out.emit(&doc, || {
        format!(
            "wrote {} ({} rows, {:.1} s, {} fixations; mean error per eye {:.1}°, both eyes {:.1}°)\nand the true gaze to {}\n",
            args.out.display(),
            summary.rows,
            summary.duration_s,
            fixations,
            summary.per_eye_mean_error_deg,
            summary.binocular_mean_error_deg,
            truth.display()
        )
    })
}

fn follow(args: FollowArgs, out: &Output) -> anyhow::Result<()> {
    let (doc, text) = follow_report(&args, out)?;
    out.emit(&doc, || text)
}

/// Runs `gaze follow`: the JSON document and the human summary.
fn follow_report(args: &FollowArgs, out: &Output) -> anyhow::Result<(serde_json::Value, String)> {
    let filter: FilterSpec = args.filter.parse().map_err(|e| bad_input(format!("--filter: {e}")))?;
    if !(args.stale_after > 0.0 && args.stale_after.is_finite()) {
        return Err(bad_input("--stale-after must be a positive number of seconds"));
    }
    if !(args.idle_timeout > 0.0 && args.idle_timeout.is_finite()) {
        return Err(bad_input("--idle-timeout must be a positive number of seconds"));
    }
    if !(0.0..=1.0).contains(&args.min_confidence) {
        return Err(bad_input("--min-confidence must be in [0, 1]"));
    }
    let stdin = args.openface.as_os_str() == "-";
    if stdin && args.live {
        return Err(bad_input("--live follows a file; standard input is read as it comes without it"));
    }
    let reader_config = reader_config(args.min_confidence, args.face_id);
    let config = RunConfig {
        filter,
        stale_after_s: args.stale_after,
        reset_gap_s: args.stale_after,
        blinks: BlinkConfig { source: args.blinks.into(), ..BlinkConfig::default() },
        fixations: (args.fixations == FixationArg::On).then(FixationConfig::default),
        ..RunConfig::default()
    };
    let calibration = match &args.calibration {
        Some(path) => Some(read_calibration(path)?),
        None => None,
    };
    if calibration.is_some() && args.mapping == MappingKind::Angle && args.angle_config.is_some() {
        return Err(bad_input("--calibration and --angle-config both give the angle mapping; use one"));
    }
    let truth_path = args.truth.clone().or_else(|| {
        let p = truth_path_for(&args.openface);
        (!stdin && p.exists()).then_some(p)
    });
    let mut mapping = target_mapping(
        args.mapping,
        args.angle_config.as_deref(),
        args.angle_gains.as_deref(),
        args.angle_origin.as_deref(),
        &config,
    )?;
    let mut correction: Option<EyeOffsets> = None;
    if let Some(c) = &calibration {
        match args.mapping {
            MappingKind::Angle => {
                let mut m = c.angle;
                if let Some(g) = &args.angle_gains {
                    let [xx, xy, yx, yy] = parse_floats::<4>(g, "--angle-gains")?;
                    m.gains_m_per_rad = [[xx, xy], [yx, yy]];
                }
                if let Some(o) = &args.angle_origin {
                    m.origin_xy = parse_floats::<2>(o, "--angle-origin")?;
                }
                mapping = TargetMapping::Angle(m);
            }
            MappingKind::Plane => {
                correction = Some(c.plane.ok_or_else(|| {
                    bad_input(format!(
                        "{}: no [plane] section (the calibration session had no pose columns): use --mapping angle",
                        args.calibration.as_ref().map_or(String::new(), |p| p.display().to_string())
                    ))
                })?);
            }
        }
    }
    let chain = ur5_rg2();
    let name = args.openface.display().to_string();
    let (trace, rows_read, skipped, followed_face, partial_pending) = if args.live {
        run_live(args, chain.clone(), config, mapping, correction, reader_config, out)?
    } else {
        let read = read_openface(&args.openface, &reader_config)?;
        if args.mapping == MappingKind::Plane && !read.columns.pose {
            return Err(bad_input(format!(
                "{name}: no pose columns (OpenFace run without -pose): the plane mapping needs the head position; \
                 use --mapping angle"
            )));
        }
        let trace = run_replay_with_mapping(chain.clone(), &read.samples, config, mapping, correction)?;
        (trace, read.rows_read, read.skipped, read.followed_face, false)
    };
    let script = match &truth_path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
            Some(read_script(&text).map_err(|e| bad_input(format!("{}: {e}", p.display())))?)
        }
        None => None,
    };
    let follower = GazeFollower::new(chain, config.follower)?;
    let metrics = evaluate(&trace, script.as_ref(), &follower);
    let mut plots = Vec::new();
    if let Some(dir) = &args.out {
        plots = write_plots(dir, &trace, script.as_ref(), &filter)?;
    }
    let doc = json!({
        "openface": args.openface.display().to_string(),
        "truth": truth_path.as_ref().map(|p| p.display().to_string()),
        "filter": filter.to_string(),
        "fixations": config.fixations,
        "mapping": mapping,
        "rows_read": rows_read,
        "rows_skipped": skipped.total(),
        "skipped": skipped,
        "followed_face": followed_face,
        "partial_line_pending": partial_pending,
        "blinks": trace.blinks,
        "calibration": args.calibration.as_ref().map(|p| p.display().to_string()),
        "lag_s": metrics.lag_s,
        "tcp_lag_s": metrics.tcp_lag_s,
        "jitter_rest_m": metrics.jitter_rest_m,
        "tracking_error_rms_m": metrics.tracking_error_rms_m,
        "fixations": metrics.fixations,
        "fixations_reached": metrics.fixations_reached,
        "time_within_stop_s": metrics.time_within_stop_s,
        "returns_home": metrics.returns_home,
        "max_tcp_speed_m_s": metrics.max_tcp_speed_m_s,
        "plots": plots,
    });
    let mut text = human_summary(args, &filter, rows_read, &skipped, &metrics, script.is_some(), &plots);
    text += &format!(
        "  blinks removed: {} ({} samples dropped, {} delayed)\n",
        trace.blinks.blinks, trace.blinks.samples_dropped, trace.blinks.samples_delayed
    );
    Ok((doc, text))
}

fn opt(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("n/a (needs --truth)".to_string(), |v| format!("{:.3} {unit}", v * scale))
}

fn human_summary(
    args: &FollowArgs,
    filter: &FilterSpec,
    rows_read: u64,
    skipped: &SkipCounts,
    m: &Metrics,
    has_truth: bool,
    plots: &[String],
) -> String {
    let mut s = format!(
        "gaze follow {} (filter {filter}, mapping {}): {rows_read} rows, {} skipped (failed {}, low confidence {}, non-finite {}, malformed {}, other face {})\n",
        args.openface.display(),
        format!("{:?}", args.mapping).to_lowercase(),
        skipped.total(),
        skipped.failed_tracking,
        skipped.low_confidence,
        skipped.non_finite,
        skipped.malformed,
        skipped.other_face
    );
    let reference = if has_truth { "true gaze" } else { "raw gaze" };
    s += &format!("  lag of the filtered gaze behind the {reference}: {}\n", opt(m.lag_s, 1.0, "s"));
    s += &format!("  lag of the TCP behind the true gaze: {}\n", opt(m.tcp_lag_s, 1.0, "s"));
    s += &format!("  jitter at rest: {}\n", opt(m.jitter_rest_m, 1e3, "mm"));
    s += &format!("  TCP tracking error (RMS): {}\n", opt(m.tracking_error_rms_m, 1e3, "mm"));
    if let (Some(f), Some(r)) = (m.fixations, m.fixations_reached) {
        s += &format!("  fixations reached within 40 mm: {r} of {f}\n");
    }
    s += &format!("  returns home: {}, largest TCP speed {:.3} m/s\n", m.returns_home, m.max_tcp_speed_m_s);
    for p in plots {
        s += &format!("  wrote {p}\n");
    }
    s
}

/// Live: tail the file, feed new rows as they arrive and tick at 125 Hz in
/// real time, until no row has come for `--idle-timeout` seconds.
fn run_live(
    args: &FollowArgs,
    chain: Chain,
    config: RunConfig,
    mapping: TargetMapping,
    correction: Option<EyeOffsets>,
    reader_config: ReaderConfig,
    out: &Output,
) -> anyhow::Result<LiveResult> {
    let mut reader = TailReader::new(&args.openface, reader_config);
    let mut pipeline = FollowLoop::with_mapping(chain, config, mapping)?.with_correction(correction);
    let mut trace = Trace { ticks: Vec::new(), samples: Vec::new(), blinks: BlinkCounts::default() };
    let mut followed_face = None;
    let mut new = Vec::new();
    let period = Duration::from_secs_f64(1.0 / config.rate_hz);
    let start = Instant::now();
    let mut last_row = Instant::now();
    let mut rows_seen = 0;
    let mut waiting_reported = false;
    let mut next_tick = start;
    // Wall clock minus OpenFace clock, fixed at the first sample.
    let mut clock_offset: Option<f64> = None;
    loop {
        new.clear();
        reader.poll(&mut new).with_context(|| format!("reading {}", args.openface.display()))?;
        let now = start.elapsed().as_secs_f64();
        // Any new row, valid or skipped, shows that OpenFace is still writing.
        if reader.rows_read() != rows_seen {
            rows_seen = reader.rows_read();
            last_row = Instant::now();
        }
        if !reader.is_open() && !waiting_reported {
            out.status(&format!("waiting for {} to appear…", args.openface.display()));
            waiting_reported = true;
        }
        if reader.column_set().is_some_and(|c| !c.pose) && matches!(mapping, TargetMapping::Ray(_)) {
            return Err(bad_input(format!(
                "{}: no pose columns (OpenFace run without -pose): use --mapping angle",
                args.openface.display()
            )));
        }
        for sample in &new {
            clock_offset.get_or_insert(now - sample.timestamp_s);
            followed_face = Some(sample.face_id);
            pipeline.push_sample(sample, now, |f| trace.samples.push(f));
        }
        let tick = pipeline.tick(now);
        // Ticks are recorded on OpenFace's clock (that of the samples and of
        // a truth file) once the first sample has fixed the offset; before
        // it the arm waits at home.
        if let Some(offset) = clock_offset {
            trace.ticks.push(Tick { t: now - offset, ..tick });
        }
        if reader.rows_read() > 0 && last_row.elapsed().as_secs_f64() > args.idle_timeout {
            break;
        }
        if reader.rows_read() == 0 && start.elapsed().as_secs_f64() > args.idle_timeout.max(60.0) {
            anyhow::bail!("{}: no OpenFace rows within {:.0} s", args.openface.display(), args.idle_timeout.max(60.0));
        }
        next_tick += period;
        if let Some(wait) = next_tick.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    trace.blinks = pipeline.blink_counts();
    Ok((trace, reader.rows_read(), reader.skipped(), followed_face, reader.pending_bytes() > 0))
}

/// What a live run gives: the trace, rows read, rows skipped, the face
/// followed and whether a cut-off last line was left unread.
type LiveResult = (Trace, u64, SkipCounts, Option<u32>, bool);

/// The reader settings of the flags.
fn reader_config(min_confidence: f64, face_id: Option<u32>) -> ReaderConfig {
    ReaderConfig { min_confidence, face: face_id.map_or(FaceChoice::FirstTracked, FaceChoice::Id) }
}

/// Reads a finished OpenFace file or standard input (`-`); bad content is
/// bad input naming the source.
fn read_openface(path: &Path, config: &ReaderConfig) -> anyhow::Result<ReadResult> {
    let name = path.display().to_string();
    let read = if path.as_os_str() == "-" {
        read_all(std::io::stdin().lock(), "stdin", config)
    } else {
        let file = File::open(path).map_err(|e| bad_input(format!("{name}: {e}")))?;
        read_all(BufReader::new(file), &name, config)
    };
    let read = read.map_err(|e| match e {
        recell_gaze::GazeError::Io { .. } => anyhow::Error::new(e),
        other => bad_input(format!("{name}: {other}")),
    })?;
    if read.samples.is_empty() {
        return Err(bad_input(format!("{name}: no valid OpenFace rows ({} read, all skipped)", read.rows_read)));
    }
    Ok(read)
}

/// Reads a calibration TOML.
fn read_calibration(path: &Path) -> anyhow::Result<GazeCalibration> {
    let text = std::fs::read_to_string(path).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
    let c: GazeCalibration = toml::from_str(&text).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
    c.angle.validate().map_err(|e| bad_input(format!("{}: [angle]: {e}", path.display())))?;
    if let Some(p) = &c.plane
        && p.eye_offsets_deg.iter().flatten().any(|v| !v.is_finite())
    {
        return Err(bad_input(format!("{}: [plane] eye_offsets_deg: values must be finite", path.display())));
    }
    Ok(c)
}

fn calibrate_command(args: CalibrateArgs, out: &Output) -> anyhow::Result<()> {
    let (doc, text) = calibrate_report(&args)?;
    out.emit(&doc, || text)
}

/// Runs `gaze calibrate`: writes the TOML, returns the JSON and the summary.
fn calibrate_report(args: &CalibrateArgs) -> anyhow::Result<(serde_json::Value, String)> {
    if !(args.settle >= 0.0 && args.settle.is_finite()) {
        return Err(bad_input("--settle must be a non-negative number of seconds"));
    }
    if !(0.0..=1.0).contains(&args.min_confidence) {
        return Err(bad_input("--min-confidence must be in [0, 1]"));
    }
    let read = read_openface(&args.openface, &reader_config(args.min_confidence, args.face_id))?;
    let text =
        std::fs::read_to_string(&args.points).map_err(|e| bad_input(format!("{}: {e}", args.points.display())))?;
    let script = read_script(&text).map_err(|e| bad_input(format!("{}: {e}", args.points.display())))?;
    let points: Vec<CalibrationPoint> = script
        .segments
        .iter()
        .filter(|s| s.fixation.is_some())
        .map(|s| CalibrationPoint {
            point_xy_m: s.point_xy_m,
            start_s: s.start_s + s.saccade_s + args.settle,
            end_s: s.end_s,
        })
        .collect();
    let run = RunConfig::default();
    let result = calibrate(&read.samples, &points, &run.mapping, run.mapping.tcp_z)
        .map_err(|e| bad_input(format!("{} with {}: {e}", args.openface.display(), args.points.display())))?;
    let toml_text = toml::to_string(&result).context("serialising the calibration")?;
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    std::fs::write(&args.out, toml_text).with_context(|| format!("writing {}", args.out.display()))?;
    let r = &result.report;
    let doc = json!({
        "openface": args.openface.display().to_string(),
        "points_file": args.points.display().to_string(),
        "out": args.out.display().to_string(),
        "points": points.len(),
        "points_used": r.points_used,
        "samples_rejected": r.samples_rejected,
        "angle": result.angle,
        "plane": result.plane,
        "angle_rms_deg": r.angle_rms_deg,
        "angle_rms_m": r.angle_rms_m,
        "plane_rms_deg": r.plane_rms_deg,
        "plane_rms_m": r.plane_rms_m,
        "per_point": r.points,
    });
    let mut text = format!(
        "gaze calibrate {}: {} of {} points used, {} samples rejected\n  angle mapping: residual RMS {:.2}° ({:.1} mm on the bench)\n",
        args.openface.display(),
        r.points_used,
        points.len(),
        r.samples_rejected,
        r.angle_rms_deg,
        r.angle_rms_m * 1e3
    );
    match (&result.plane, r.plane_rms_deg, r.plane_rms_m) {
        (Some(p), Some(deg), m) => {
            let o = p.eye_offsets_deg;
            text += &format!(
                "  plane mapping: eye offsets ({:.2}°, {:.2}°) and ({:.2}°, {:.2}°), residual RMS {deg:.2}° ({} on the bench)\n",
                o[0][0],
                o[0][1],
                o[1][0],
                o[1][1],
                m.map_or("n/a".into(), |m| format!("{:.1} mm", m * 1e3))
            );
        }
        _ => text += "  plane mapping: not fitted (no pose columns)\n",
    }
    text += &format!("  wrote {}\n", args.out.display());
    Ok((doc, text))
}

/// The plots of figs. 4.12–4.17: gaze and TCP paths in the plane, x and y
/// over time; and the trace as CSV.
pub(crate) fn write_plots(
    dir: &Path,
    trace: &Trace,
    script: Option<&Script>,
    filter: &FilterSpec,
) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let raw: Vec<(f64, f64)> = trace.samples.iter().map(|s| (s.raw_xy[0], s.raw_xy[1])).collect();
    let filtered: Vec<(f64, f64)> = trace.samples.iter().map(|s| (s.filtered_xy[0], s.filtered_xy[1])).collect();
    let tcp: Vec<(f64, f64)> = trace.ticks.iter().step_by(5).map(|t| (t.tcp[0], t.tcp[1])).collect();
    let title = format!("Gaze point and TCP in the work plane (filter {filter})");
    let mut series = vec![
        Series::scatter("raw gaze", raw.clone()),
        Series::line(format!("gaze ({filter})"), filtered.clone()),
        Series::line("TCP", tcp),
    ];
    if let Some(script) = script {
        let truth: Vec<(f64, f64)> =
            trace.ticks.iter().step_by(5).map(|t| script.point_at(t.t)).map(|p| (p.x, p.y)).collect();
        series.push(Series::line("true gaze", truth));
    }
    let path_svg = dir.join("gaze_path.svg");
    line_chart(&path_svg, &ChartSpec::new(&title, "x [m]", "y [m]").equal(), &series)?;
    let mut files = vec![path_svg.display().to_string()];
    for (axis, name) in [(0usize, "x"), (1, "y")] {
        let mut series = vec![
            Series::line(
                format!("gaze ({filter})"),
                trace.samples.iter().map(|s| (s.t, s.filtered_xy[axis])).collect(),
            ),
            Series::line("TCP", trace.ticks.iter().step_by(5).map(|t| (t.t, t.tcp[axis])).collect()),
        ];
        if let Some(script) = script {
            series.push(Series::line(
                "true gaze",
                trace.ticks.iter().step_by(5).map(|t| (t.t, script.point_at(t.t)[axis])).collect(),
            ));
        }
        let svg = dir.join(format!("gaze_{name}_time.svg"));
        let title = format!("{name} of the gaze point and the TCP over time (filter {filter})");
        line_chart(&svg, &ChartSpec::new(&title, "t [s]", &format!("{name} [m]")), &series)?;
        files.push(svg.display().to_string());
    }
    let csv = dir.join("gaze_trace.csv");
    let mut w = BufWriter::new(File::create(&csv).with_context(|| format!("creating {}", csv.display()))?);
    writeln!(w, "t_s,target_x_m,target_y_m,tcp_x_m,tcp_y_m,tcp_z_m,mode")?;
    for t in &trace.ticks {
        let (x, y) =
            t.target_xy.map_or((String::new(), String::new()), |p| (format!("{:.5}", p[0]), format!("{:.5}", p[1])));
        writeln!(w, "{:.4},{x},{y},{:.5},{:.5},{:.5},{:?}", t.t, t.tcp[0], t.tcp[1], t.tcp[2], t.mode)?;
    }
    w.flush().with_context(|| format!("writing {}", csv.display()))?;
    files.push(csv.display().to_string());
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("recell-gaze-cli-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn follow_args(csv: &Path) -> FollowArgs {
        FollowArgs {
            openface: csv.to_path_buf(),
            live: false,
            filter: "mean:5".into(),
            mapping: MappingKind::Plane,
            angle_config: None,
            angle_gains: None,
            angle_origin: None,
            truth: None,
            stale_after: 1.0,
            idle_timeout: 5.0,
            min_confidence: 0.75,
            face_id: None,
            blinks: BlinkArg::Auto,
            fixations: FixationArg::On,
            calibration: None,
            out: None,
        }
    }

    fn is_bad_input(e: &anyhow::Error) -> bool {
        e.downcast_ref::<crate::output::BadInput>().is_some()
    }

    #[test]
    fn mapping_flags_select_and_configure_the_angle_mapping() {
        let run = RunConfig::default();
        assert_eq!(
            target_mapping(MappingKind::Plane, None, None, None, &run).unwrap(),
            TargetMapping::Ray(run.mapping)
        );
        let calibrated = SetupGeometry::default().angle_mapping(ANGLE_CALIBRATION_CENTRE_XY);
        assert_eq!(
            target_mapping(MappingKind::Angle, None, None, None, &run).unwrap(),
            TargetMapping::Angle(calibrated)
        );
        let dir = scratch("mapping");
        let file = dir.join("angle.toml");
        std::fs::write(&file, "origin_xy = [-0.5, 0.1]\ngains_m_per_rad = [[0.0, -2.0], [1.5, 0.0]]\ntcp_z = 0.25\n")
            .unwrap();
        let from_file = target_mapping(MappingKind::Angle, Some(&file), None, None, &run).unwrap();
        let expected =
            LinearAngleMapping { origin_xy: [-0.5, 0.1], gains_m_per_rad: [[0.0, -2.0], [1.5, 0.0]], tcp_z: 0.25 };
        assert_eq!(from_file, TargetMapping::Angle(expected));
        // Flags override the file.
        let overridden =
            target_mapping(MappingKind::Angle, Some(&file), Some("1,2,3,4"), Some("-0.6, 0.05"), &run).unwrap();
        assert_eq!(
            overridden,
            TargetMapping::Angle(LinearAngleMapping {
                origin_xy: [-0.6, 0.05],
                gains_m_per_rad: [[1.0, 2.0], [3.0, 4.0]],
                ..expected
            })
        );
        // Bad input names the flag or the file.
        for (kind, config, gains, origin, needle) in [
            (MappingKind::Plane, None, Some("1,2,3,4"), None, "--mapping angle"),
            (MappingKind::Angle, None, Some("1,2,3"), None, "--angle-gains"),
            (MappingKind::Angle, None, None, Some("x,1"), "--angle-origin"),
            (MappingKind::Angle, None, None, Some("inf,1"), "--angle-origin"),
        ] {
            let e = target_mapping(kind, config, gains, origin, &run).unwrap_err();
            assert!(is_bad_input(&e) && e.to_string().contains(needle), "{e}");
        }
        std::fs::write(&file, "origin_xy = [-0.5, 0.1]\ntcp_z = 0.25\n").unwrap();
        let e = target_mapping(MappingKind::Angle, Some(&file), None, None, &run).unwrap_err();
        assert!(is_bad_input(&e) && e.to_string().contains("angle.toml"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn follow_with_the_angle_mapping_traces_the_rectangle() {
        let dir = scratch("follow");
        let csv = dir.join("gaze.csv");
        let out = Output::new(true);
        simulate(SimulateArgs { out: csv.clone(), seed: 3, scenario: Scenario::Openface, spaced: false }, &out)
            .unwrap();
        let (plane, _) = follow_report(&follow_args(&csv), &out).unwrap();
        let angle_args = FollowArgs { mapping: MappingKind::Angle, ..follow_args(&csv) };
        let (angle, text) = follow_report(&angle_args, &out).unwrap();
        assert!(text.contains("mapping angle"), "{text}");
        assert_eq!(angle["mapping"]["kind"], "angle");
        assert_eq!(plane["mapping"]["kind"], "ray");
        let fixations = angle["fixations"].as_u64().unwrap();
        // The calibrated angle mapping is the ray's first-order model: the
        // arm reaches nearly every fixation, tracking nearly as well.
        assert!(plane["fixations_reached"].as_u64().unwrap() + 1 >= fixations, "{plane}");
        assert!(angle["fixations_reached"].as_u64().unwrap() + 2 >= fixations, "{angle}");
        let (ea, ep) =
            (angle["tracking_error_rms_m"].as_f64().unwrap(), plane["tracking_error_rms_m"].as_f64().unwrap());
        assert!(ea < ep + 0.03, "angle {ea} vs plane {ep}");
        // Swapped gains (x from the horizontal angle) miss the rectangle.
        let swapped = FollowArgs { angle_gains: Some("1.9,0,0,-1.9".into()), ..angle_args };
        let (bad, _) = follow_report(&swapped, &out).unwrap();
        assert!(bad["tracking_error_rms_m"].as_f64().unwrap() > ep + 0.1, "{bad}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_file_without_pose_columns_follows_with_the_angle_mapping_only() {
        use recell_gaze::synth::Artefacts;
        let dir = scratch("nopose");
        let csv = dir.join("gaze_only.csv");
        let config = SynthConfig {
            seed: 4,
            artefacts: Artefacts { pose: false, ..Artefacts::default() },
            ..SynthConfig::default()
        };
        let mut file = BufWriter::new(File::create(&csv).unwrap());
        write_session(&config, &mut file).unwrap();
        file.flush().unwrap();
        drop(file);
        let out = Output::new(true);
        let e = follow_report(&follow_args(&csv), &out).unwrap_err();
        assert!(is_bad_input(&e) && e.to_string().contains("no pose columns"), "{e}");
        let (doc, _) = follow_report(&FollowArgs { mapping: MappingKind::Angle, ..follow_args(&csv) }, &out).unwrap();
        assert!(doc["rows_read"].as_u64().unwrap() > 900);
        assert!(doc["blinks"]["blinks"].as_u64().unwrap() > 0, "{doc}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn calibrate_writes_what_follow_reads_and_names_bad_points_files() {
        let dir = scratch("calibrate");
        let csv = dir.join("calib.csv");
        let out = Output::new(true);
        simulate(SimulateArgs { out: csv.clone(), seed: 2, scenario: Scenario::Dissertation, spaced: true }, &out)
            .unwrap();
        let toml_path = dir.join("operator.toml");
        let args = CalibrateArgs {
            openface: csv.clone(),
            points: truth_path_for(&csv),
            settle: 0.3,
            min_confidence: 0.75,
            face_id: None,
            out: toml_path.clone(),
        };
        let (doc, text) = calibrate_report(&args).unwrap();
        assert!(text.contains("eye offsets"), "{text}");
        assert_eq!(doc["points"].as_u64(), Some(12));
        assert!(doc["plane_rms_deg"].as_f64().unwrap() < 1.5, "{doc}");
        let written = read_calibration(&toml_path).unwrap();
        assert!(written.plane.is_some());
        for mapping in [MappingKind::Plane, MappingKind::Angle] {
            let follow = FollowArgs { mapping, calibration: Some(toml_path.clone()), ..follow_args(&csv) };
            let (doc, _) = follow_report(&follow, &out).unwrap();
            assert!(doc["fixations_reached"].as_u64().unwrap() >= 10, "{doc}");
        }
        // A points file with a bad row names the file and the line.
        let bad = dir.join("points.csv");
        std::fs::write(&bad, "fixation,start_s,end_s,saccade_s,x_m,y_m\n0,1,5,0.06,-0.6,0.1\n1,6,x,0.06,-0.6,0.2\n")
            .unwrap();
        let e = calibrate_report(&CalibrateArgs { points: bad, ..args }).unwrap_err();
        assert!(is_bad_input(&e) && e.to_string().contains("points.csv") && e.to_string().contains("line 3"), "{e}");
        std::fs::write(&toml_path, "[angle]\norigin_xy = [0.0, 0.0]\n").unwrap();
        let e = read_calibration(&toml_path).unwrap_err();
        assert!(is_bad_input(&e) && e.to_string().contains("operator.toml"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
