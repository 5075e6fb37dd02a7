//! Input-to-command latency of the bridge against a CycloneDDS peer, on
//! loopback: the peer (`examples/latency_peer.py`, the `cyclonedds` Python
//! package) publishes base poses carrying a sequence number, the bridge's
//! control loop answers each with a `/cmd_vel` echoing it, and the peer
//! times publish → command received. Prints p50, p90, p99 and max.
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

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let mut numbers = args.iter().filter(|a| !a.starts_with("--"));
    let samples: usize = numbers.next().map_or(Ok(3000), |s| s.parse())?;
    let rate_hz: f64 = numbers.next().map_or(Ok(500.0), |s| s.parse())?;
    if samples < 1 || !(rate_hz > 0.0) {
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
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/latency_peer.py");
    let out = Command::new("python3")
        .arg(&peer)
        .arg(samples.to_string())
        .arg(rate_hz.to_string())
        .env("CYCLONEDDS_URI", CYCLONE_LO)
        .output()?;
    stop.store(true, Ordering::Relaxed);
    let stats = looper.join().map_err(|_| "the control loop panicked")??;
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
    let max_ms = answered[answered.len() - 1] * 1e3;
    if json {
        let doc = serde_json::json!({
            "samples": samples, "answered": answered.len(), "rate_hz": rate_hz,
            "p50_ms": ms(0.5), "p90_ms": ms(0.9), "p99_ms": ms(0.99), "max_ms": max_ms,
            "published": stats.published,
        });
        println!("{doc}");
    } else {
        println!(
            "input -> command over CycloneDDS on loopback, {} of {samples} poses answered at {rate_hz} Hz:\n  \
             p50 {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            answered.len(),
            ms(0.5),
            ms(0.9),
            ms(0.99),
            max_ms
        );
    }
    Ok(())
}
