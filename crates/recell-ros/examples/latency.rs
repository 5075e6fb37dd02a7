//! Input-to-command latency of the bridge against a CycloneDDS peer, on
//! loopback: the peer (`examples/latency_peer.py`, the `cyclonedds` Python
//! package) publishes base poses carrying a sequence number, the bridge's
//! control loop answers each with a `/cmd_vel` echoing it, and the peer
//! times publish → command received. Prints p50, p90, p99 and max; then
//! the same for a baseline measured in the same run, a CycloneDDS echo in
//! Python (`examples/latency_echo.py`) in the bridge's place, and the ratios.
//!
//! ```sh
//! cargo run --release -p recell-ros --example latency -- [SAMPLES [RATE_HZ]] [--json]
//! ```
//!
//! Both sides stay on loopback: the bridge's default `networks` and a
//! Cyclone configuration with only `lo` (unicast discovery to 127.0.0.1,
//! so no multicast is needed on it).

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use recell_ros::msg::{Twist, Vector3};
use recell_ros::{BridgeConfig, Commands, Freshness, RosBridge, run_loop};

/// Cyclone on loopback only, finding the bridge by unicast.
const CYCLONE_LO: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" \
     multicast=\"false\"/></Interfaces></General><Discovery><Peers><Peer address=\"127.0.0.1\"/></Peers>\
     <ParticipantIndex>auto</ParticipantIndex></Discovery></Domain></CycloneDDS>";

fn quantile(sorted: &[f64], p: f64) -> f64 {
    sorted[((p * sorted.len() as f64) as usize).min(sorted.len() - 1)]
}

/// Latency quantiles of the poses answered, ms.
struct Figures {
    answered: usize,
    p50_ms: f64,
    p90_ms: f64,
    p99_ms: f64,
    max_ms: f64,
}

impl Figures {
    fn line(&self) -> String {
        format!(
            "{:5} answered: p50 {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            self.answered, self.p50_ms, self.p90_ms, self.p99_ms, self.max_ms
        )
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "answered": self.answered, "p50_ms": self.p50_ms, "p90_ms": self.p90_ms,
            "p99_ms": self.p99_ms, "max_ms": self.max_ms,
        })
    }
}

/// Runs the peer against whoever echoes poses on the graph now.
fn measure(samples: usize, rate_hz: f64) -> Result<Figures, Box<dyn std::error::Error>> {
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/latency_peer.py");
    let out = Command::new("python3")
        .arg(&peer)
        .arg(samples.to_string())
        .arg(rate_hz.to_string())
        .env("CYCLONEDDS_URI", CYCLONE_LO)
        .output()?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!("peer failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr)).into());
    }
    let report: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("{}"))?;
    let all = report["latency_s"].as_array().ok_or("peer report without latencies")?;
    let mut answered: Vec<f64> = all.iter().filter_map(|v| v.as_f64()).collect();
    if answered.is_empty() {
        return Err("no pose was answered".into());
    }
    answered.sort_by(f64::total_cmp);
    let ms = |p: f64| quantile(&answered, p) * 1e3;
    Ok(Figures {
        answered: answered.len(),
        p50_ms: ms(0.5),
        p90_ms: ms(0.9),
        p99_ms: ms(0.99),
        max_ms: answered[answered.len() - 1] * 1e3,
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let mut numbers = args.iter().filter(|a| !a.starts_with("--"));
    let samples: usize = numbers.next().map_or(Ok(3000), |s| s.parse())?;
    let rate_hz: f64 = numbers.next().map_or(Ok(500.0), |s| s.parse())?;
    if samples < 1 || rate_hz.is_nan() || rate_hz <= 0.0 {
        return Err("SAMPLES must be at least 1 and RATE_HZ positive".into());
    }
    let mut bridge = RosBridge::new(BridgeConfig::default())?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop_loop = Arc::clone(&stop);
    let looper = std::thread::spawn(move || {
        // The controller echoes the pose's x as the forward speed.
        run_loop(&mut bridge, 100.0, Freshness::none(), 0, &stop_loop, |inputs, _| {
            let x = inputs.base_pose.as_ref()?.message.pose.pose.position.x;
            Some(Commands {
                base: Twist { linear: Vector3 { x, y: 0.0, z: 0.0 }, angular: Vector3::default() },
                ..Commands::zero(0)
            })
        })
    });
    let recell = measure(samples, rate_hz);
    stop.store(true, Ordering::Relaxed);
    looper.join().map_err(|_| "the control loop panicked")??;
    let recell = recell?;
    let examples = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut echo =
        Command::new("python3").arg(examples.join("latency_echo.py")).env("CYCLONEDDS_URI", CYCLONE_LO).spawn()?;
    let baseline = measure(samples, rate_hz);
    echo.kill()?;
    echo.wait()?;
    let baseline = baseline?;
    if json {
        let doc = serde_json::json!({
            "samples": samples, "rate_hz": rate_hz, "recell": recell.json(), "cyclone_python_echo": baseline.json(),
            "p99_ratio": recell.p99_ms / baseline.p99_ms, "p50_ratio": recell.p50_ms / baseline.p50_ms,
        });
        println!("{doc}");
    } else {
        println!("input -> command over CycloneDDS on loopback, {samples} poses at {rate_hz} Hz:");
        println!("  recell bridge            {}", recell.line());
        println!("  Cyclone echo in Python   {}", baseline.line());
        println!(
            "  ratio recell / echo: p50 {:.2}, p99 {:.2}",
            recell.p50_ms / baseline.p50_ms,
            recell.p99_ms / baseline.p99_ms
        );
    }
    Ok(())
}
