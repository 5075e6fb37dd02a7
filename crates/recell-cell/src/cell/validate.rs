//! The cell file's checks: every field in its range, with its path.

use super::{CellError, CellFile};

pub(super) type FieldErr<'a> = dyn Fn(&str, String) -> CellError + 'a;

/// The most annealing chains a cell may ask the planner for.
pub const MAX_CHAINS: u64 = 256;
/// The most annealing iterations per chain.
pub const MAX_ITERATIONS: u64 = 100_000_000;
/// The most control ticks of a simulated run (`sim.max_time_s × robot.task.rate_hz`).
pub const MAX_TICKS: u64 = 100_000_000;
/// The most recorded samples of a simulated run (`sim.max_time_s / sim.record_every_s`):
/// about 1 GB of recording.
pub const MAX_RECORDED_SAMPLES: u64 = 200_000;

pub(super) fn check_file(f: &CellFile, field: &FieldErr) -> Result<(), CellError> {
    use recell_core::limits::{self, Range};
    let range = |name: &str, r: Range, v: f64| -> Result<(), CellError> {
        r.check(name, v).map(|_| ()).map_err(|e| field(&e.field, format!("{}: expected {}", e.value, e.range)))
    };
    let positions = |name: &str, v: &[f64]| -> Result<(), CellError> {
        for (i, x) in v.iter().enumerate() {
            range(&format!("{name}[{i}]"), limits::POSITION_M, *x)?;
        }
        Ok(())
    };
    // A pose `[x, y, heading_deg]`.
    let pose = |name: &str, v: &[f64; 3]| -> Result<(), CellError> {
        positions(name, &v[..2])?;
        range(&format!("{name}[2]"), limits::ANGLE_DEG, v[2])
    };
    let count = |name: &str, v: u64, min: u64, max: u64| -> Result<(), CellError> {
        limits::check_count(name, v, min, max, None).map(|_| ()).map_err(|e| field(name, e.to_string()))
    };
    count("plan.chains", f.plan.chains as u64, 1, MAX_CHAINS)?;
    count("plan.iterations", f.plan.iterations, 1, MAX_ITERATIONS)?;
    let w = &f.workbench;
    positions("workbench.center_m", &w.center_m)?;
    positions("workbench.pack_origin_in_world_m", &w.pack_origin_in_world_m)?;
    for (i, v) in w.size_m.iter().enumerate() {
        range(&format!("workbench.size_m[{i}]"), limits::LENGTH_M, *v)?;
    }
    for (i, v) in w.field_size_m.iter().enumerate() {
        range(&format!("workbench.field_size_m[{i}]"), limits::LENGTH_M, *v)?;
        if *v < w.size_m[i] {
            return Err(field(
                &format!("workbench.field_size_m[{i}]"),
                format!("{v} is smaller than the table ({})", w.size_m[i]),
            ));
        }
    }
    range("workbench.height_m", limits::LENGTH_M, w.height_m)?;
    range("workbench.field_gamma", limits::GAIN, w.field_gamma)?;
    range("workbench.field_k", limits::GAIN, w.field_k)?;
    for (i, z) in f.zones.iter().enumerate() {
        if let Some(s) = &z.robot_station {
            pose(&format!("zone[{i}].robot_station"), s)?;
        }
        for (name, v) in [
            ("robot_target_m", z.robot_target_m.map(|v| v.to_vec())),
            ("operator_spot", z.operator_spot.map(|v| v.to_vec())),
            ("operator_target_m", z.operator_target_m.map(|v| v.to_vec())),
        ] {
            if let Some(v) = v {
                positions(&format!("zone[{i}].{name}"), &v)?;
            }
        }
        if let Some(s) = z.robot_station {
            let (dx, dy) = ((s[0] - w.center_m[0]).abs(), (s[1] - w.center_m[1]).abs());
            if dx < w.size_m[0] / 2.0 && dy < w.size_m[1] / 2.0 {
                return Err(field(
                    &format!("zone[{i}].robot_station"),
                    format!("({}, {}) is on the table", s[0], s[1]),
                ));
            }
        }
    }
    let r = &f.robot;
    if recell_sim::base::BaseModel::by_name(&r.base).is_none() {
        return Err(field("robot.base", format!("unknown base '{}' (turtlebot3, tiago)", r.base)));
    }
    if r.arm.parse::<recell_kin::Robot>().is_err() {
        return Err(field("robot.arm", format!("unknown arm '{}'", r.arm)));
    }
    let dof = r.arm.parse::<recell_kin::Robot>().map(|a| a.home().len()).unwrap_or(0);
    if r.lock_joint > dof {
        return Err(field(
            "robot.lock_joint",
            format!("{}: expected 0 (none) or a joint number 1..={dof} of the {}", r.lock_joint, r.arm),
        ));
    }
    range("robot.lock_value_rad", limits::ANGLE_RAD, r.lock_value_rad)?;
    positions("robot.arm_mount_m", &r.arm_mount_m)?;
    pose("robot.start", &r.start)?;
    positions("robot.camera.position_m", &r.camera.position_m)?;
    range("robot.camera.pitch_down_deg", Range::closed(-90.0, 90.0, "°"), r.camera.pitch_down_deg)?;
    range("robot.camera.blur_px", Range::closed(0.0, 100.0, "px"), r.camera.blur_px)?;
    range("robot.camera.noise", Range::closed(0.0, 255.0, "grey levels"), r.camera.noise)?;
    let n = &r.nav;
    range("robot.nav.gain", limits::GAIN, n.gain)?;
    range("robot.nav.accel_m_s2", limits::ACCEL_M_S2, n.accel_m_s2)?;
    range("robot.nav.v_max_m_s", limits::SPEED_M_S, n.v_max_m_s)?;
    range("robot.nav.omega_max_rad_s", limits::ANGULAR_SPEED_RAD_S, n.omega_max_rad_s)?;
    range("robot.nav.goal_tolerance_m", limits::LENGTH_M, n.goal_tolerance_m)?;
    range("robot.nav.goal_sigma", limits::GAIN, n.goal_sigma)?;
    range("robot.nav.operator_field_radius_m", limits::LENGTH_M, n.operator_field_radius_m)?;
    range("robot.nav.pose_jump_m", limits::LENGTH_M, n.pose_jump_m)?;
    range("robot.nav.operator_beta", limits::GAIN_OR_ZERO, n.operator_beta)?;
    range("robot.nav.pose_jump_hold_s", limits::DURATION_OR_ZERO_S, n.pose_jump_hold_s)?;
    n.pose_sensor.validate().map_err(|e| field("robot.nav.pose_sensor", e.to_string()))?;
    let t = &r.task;
    range("robot.task.approach_s", limits::DURATION_S, t.approach_s)?;
    range("robot.task.lift_s", limits::DURATION_S, t.lift_s)?;
    range("robot.task.return_s", limits::DURATION_S, t.return_s)?;
    range("robot.task.rate_hz", Range::closed(1.0, 10_000.0, "Hz"), t.rate_hz)?;
    range("robot.task.lift_m", Range::closed(0.0, 10.0, "m"), t.lift_m)?;
    range("robot.task.hover_m", Range::closed(0.0, 10.0, "m"), t.hover_m)?;
    range("robot.task.lift_stall_s", limits::DURATION_OR_ZERO_S, t.lift_stall_s)?;
    range("robot.task.approach_stall_s", limits::DURATION_OR_ZERO_S, t.approach_stall_s)?;
    r.control.validate().map_err(|e| field("robot.control", e.to_string()))?;
    let o = &f.operator;
    positions("operator.start", &o.start)?;
    range("operator.walk_speed_m_s", limits::SPEED_M_S, o.walk_speed_m_s)?;
    if let Some(b) = &o.tool_board {
        positions("operator.tool_board", b)?;
    }
    for (i, c) in o.corners.iter().enumerate() {
        positions(&format!("operator.corners[{i}]"), c)?;
    }
    range("operator.reach_period_s", limits::DURATION_S, o.reach_period_s)?;
    let b = &o.body;
    for (name, v) in [
        ("head_radius_m", b.head_radius_m),
        ("torso_radius_m", b.torso_radius_m),
        ("upper_arm_radius_m", b.upper_arm_radius_m),
        ("forearm_radius_m", b.forearm_radius_m),
        ("hand_radius_m", b.hand_radius_m),
        ("thigh_radius_m", b.thigh_radius_m),
        ("shin_radius_m", b.shin_radius_m),
    ] {
        range(&format!("operator.body.{name}"), Range::closed(0.0, 2.0, "m"), v)?;
    }
    if f.kinects.is_empty() {
        return Err(field("kinect", "at least one skeleton camera is needed".into()));
    }
    count("kinect (cameras)", f.kinects.len() as u64, 1, 64)?;
    for (i, k) in f.kinects.iter().enumerate() {
        positions(&format!("kinect[{i}].position_m"), &k.position_m)?;
        for (j, a) in k.rpy_deg.iter().enumerate() {
            range(&format!("kinect[{i}].rpy_deg[{j}]"), limits::ANGLE_DEG, *a)?;
        }
        k.sensor.validate().map_err(|e| field(&format!("kinect[{i}].sensor"), e.to_string()))?;
    }
    f.safety.supervisor.validate().map_err(|e| field("safety.supervisor", e.to_string()))?;
    let fu = &f.safety.fusion;
    range("safety.fusion.max_age_s", limits::DURATION_S, fu.max_age_s)?;
    range("safety.fusion.tracked_weight", limits::GAIN_OR_ZERO, fu.tracked_weight)?;
    range("safety.fusion.inferred_weight", limits::GAIN_OR_ZERO, fu.inferred_weight)?;
    if let Some(g) = &f.gaze {
        range("gaze.lead_s", limits::DURATION_OR_ZERO_S, g.lead_s)?;
        range("gaze.accuracy", limits::PROBABILITY, g.accuracy)?;
        count("gaze.lookahead", g.lookahead as u64, 1, 10_000)?;
        range("gaze.avoid_radius_m", limits::LENGTH_OR_ZERO_M, g.avoid_radius_m)?;
    }
    range("sim.max_time_s", limits::DURATION_S, f.sim.max_time_s)?;
    range("sim.record_every_s", Range::closed(1.0 / t.rate_hz, 3600.0, "s"), f.sim.record_every_s).map_err(
        |e| match e {
            CellError::Field { file, field, message } => CellError::Field {
                file,
                field,
                message: format!("{message} (from one control step, 1 / robot.task.rate_hz)"),
            },
            other => other,
        },
    )?;
    count(
        "sim.max_time_s × robot.task.rate_hz (control ticks)",
        (f.sim.max_time_s * t.rate_hz).ceil() as u64,
        1,
        MAX_TICKS,
    )?;
    count(
        "sim.max_time_s / sim.record_every_s (recorded samples)",
        (f.sim.max_time_s / f.sim.record_every_s).ceil() as u64,
        1,
        MAX_RECORDED_SAMPLES,
    )?;
    range("sim.slam_bias_std_m", limits::LENGTH_OR_ZERO_M, f.sim.slam_bias_std_m)?;
    range("sim.slam_bias_std_rad", Range::closed(0.0, std::f64::consts::TAU, "rad"), f.sim.slam_bias_std_rad)?;
    range("ros.rate_hz", Range::closed(1.0, 10_000.0, "Hz"), f.ros.rate_hz)?;
    range("ros.max_input_age_s", limits::DURATION_S, f.ros.max_input_age_s)?;
    range("ros.max_image_age_s", limits::DURATION_S, f.ros.max_image_age_s)?;
    let r = &f.replan;
    range("replan.pace_margin", Range::above(0.0, 10.0, ""), r.pace_margin)?;
    range("replan.min_interval_s", limits::DURATION_OR_ZERO_S, r.min_interval_s)?;
    count("replan.localisation_attempts", u64::from(r.localisation_attempts), 1, 1_000_000)?;
    count("replan.initial_runs", r.initial_runs, 1, 1_000_000)?;
    count("replan.iterations", r.iterations, 0, 10_000_000)?;
    for (name, topic) in [
        ("ros.camera_topic", &f.ros.camera_topic),
        ("ros.operator_task_topic", &f.ros.operator_task_topic),
        ("ros.operator_done_topic", &f.ros.operator_done_topic),
        ("ros.operator_start_topic", &f.ros.operator_start_topic),
        ("ros.operator_next_topic", &f.ros.operator_next_topic),
        ("ros.camera_trigger_topic", &f.ros.camera_trigger_topic),
        ("ros.joint_states_topic", &f.ros.joint_states_topic),
        ("ros.arm_command_topic", &f.ros.arm_command_topic),
        ("ros.cmd_vel_topic", &f.ros.cmd_vel_topic),
    ] {
        let absolute = topic.starts_with('/') && topic.len() > 1 && !topic.contains(char::is_whitespace);
        if !topic.is_empty() && !absolute {
            return Err(field(name, format!("'{topic}' is not an absolute topic name (or empty for none)")));
        }
    }
    for (i, a) in f.ros.interfaces.iter().enumerate() {
        if a.parse::<std::net::IpAddr>().is_err() {
            return Err(field(&format!("ros.interfaces[{i}]"), format!("'{a}' is not an IP address")));
        }
    }
    if f.ros.interfaces.is_empty() {
        return Err(field("ros.interfaces", "names no interface (loopback is \"127.0.0.1\")".into()));
    }
    for (i, a) in f.ros.peers.iter().enumerate() {
        if a.parse::<std::net::Ipv4Addr>().is_err() {
            return Err(field(&format!("ros.peers[{i}]"), format!("'{a}' is not an IPv4 address")));
        }
    }
    let name_ok = |n: &str| n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    for (name, value) in [
        ("ros.arm_controller", &f.ros.arm_controller),
        ("ros.joint_prefix", &f.ros.joint_prefix),
        ("ros.base_frame", &f.ros.base_frame),
    ] {
        if !name_ok(value) {
            return Err(field(name, format!("'{value}' is not a ROS name (letters, digits and _)")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::cell::{ArmDriver, BUNDLED_CELL, BaseDriver, Cell};

    /// The bundled cell with one replacement, loaded: the error's text.
    fn refused(from: &str, to: &str) -> String {
        let text = BUNDLED_CELL.replacen(from, to, 1);
        assert_ne!(text, BUNDLED_CELL, "{from}");
        Cell::from_toml_str(&text, "cell.toml", None).unwrap_err().to_string()
    }

    #[test]
    fn counts_that_set_memory_and_work_are_bounded() {
        // Regression: 2³² chains tried to allocate 343 GB.
        let e = refused("chains = 2", "chains = 4294967296");
        assert!(e.contains("cell.toml") && e.contains("plan.chains = 4294967296") && e.contains("[1, 256]"), "{e}");
        let e = refused("iterations = 60000", "iterations = 18446744073709551615");
        assert!(e.contains("plan.iterations"), "{e}");
        // Regression: record_every_s = 1e-320 wrote 163 MB for 200 s.
        let e = refused("record_every_s = 0.5", "record_every_s = 1e-320");
        assert!(e.contains("sim.record_every_s: 1e-320") && e.contains("one control step"), "{e}");
        let e = refused("record_every_s = 0.5", "record_every_s = 0.01");
        assert!(e.contains("recorded samples") && e.contains("200000"), "{e}");
    }

    #[test]
    fn fields_that_would_fail_mid_run_are_refused_at_load() {
        // Regression: rate_hz = 1e-320 failed mid-run with "joint 1 is not a finite number".
        let task = BUNDLED_CELL.find("[robot.task]").unwrap();
        let rate = task + BUNDLED_CELL[task..].find("rate_hz = 100.0").unwrap();
        let text = format!("{}rate_hz = 1e-320{}", &BUNDLED_CELL[..rate], &BUNDLED_CELL[rate + 15..]);
        let e = Cell::from_toml_str(&text, "cell.toml", None).unwrap_err().to_string();
        assert!(e.contains("robot.task.rate_hz: 1e-320") && e.contains("[1, 10000] Hz"), "{e}");
        let e = refused("v_max_m_s = 0.3", "v_max_m_s = 1e308");
        assert!(e.contains("robot.nav.v_max_m_s: 1e308") && e.contains("m/s"), "{e}");
        let e = refused("rpy_deg = [0.0, 20.0, 40.0]", "rpy_deg = [1e308, 20.0, 40.0]");
        assert!(e.contains("kinect[0].rpy_deg[0]") && e.contains("°"), "{e}");
        let e = refused("max_time_s = 7200.0", "max_time_s = 1e308");
        assert!(e.contains("sim.max_time_s"), "{e}");
        let e = refused("robot_station = [0.0, 1.25, -90.0]", "robot_station = [0.0, -1e308, -90.0]");
        assert!(e.contains("zone[0].robot_station[1]") && e.contains("[-10000, 10000] m"), "{e}");
    }

    #[test]
    fn ros_profiles_and_peers_are_checked_with_their_field() {
        let e = refused("peers = []", "peers = [\"10.0.0.300\"]");
        assert!(e.contains("ros.peers[0]"), "{e}");
        let e = refused("interfaces = [\"127.0.0.1\"]", "interfaces = []");
        assert!(e.contains("ros.interfaces"), "{e}");
        let e = refused("arm = \"recell\"", "arm = \"kuka\"");
        assert!(e.contains("kuka") && e.contains("franka"), "{e}");
        let e = refused("base = \"twist\"", "base = \"twist\"\narm_controller = \"my controller\"");
        assert!(e.contains("ros.arm_controller"), "{e}");
        let text = BUNDLED_CELL.replacen("arm = \"recell\"", "arm = \"ur\"", 1).replacen(
            "base = \"twist\"",
            "base = \"nav2-jazzy\"",
            1,
        );
        let cell = Cell::from_toml_str(&text, "cell.toml", None).unwrap();
        assert_eq!((cell.file.ros.arm, cell.file.ros.base), (ArmDriver::Ur, BaseDriver::Nav2Jazzy));
    }
}
