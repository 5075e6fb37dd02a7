//! Nobody else on the wire: a CycloneDDS peer on a second network (a veth
//! pair from the test's namespace to a namespace of its own, both created
//! here) announces itself to the recell host by unicast and publishes base
//! poses. With the default `networks` (loopback) the bridge hears nothing of
//! it (and the peer's writer never matches, so recell did not even process
//! its discovery); with the veth's address among `networks` it is heard;
//! with an allow-list of peers only a listed source is.
//!
//! Ignored by default where `cyclonedds` is not installed (`.ci/run`
//! installs it) or a network namespace cannot be created.

use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use recell_ros::{BridgeConfig, RosBridge};

const HERE: Ipv4Addr = Ipv4Addr::new(10, 77, 0, 1);
const PEER: Ipv4Addr = Ipv4Addr::new(10, 77, 0, 2);

fn ip(args: &str) {
    let ok = Command::new("ip").args(args.split(' ')).status().map(|s| s.success());
    assert!(matches!(ok, Ok(true)), "ip {args}");
}

/// Runs the peer in a new namespace joined to this one by a veth pair for
/// `duration_s`, with a bridge of `config` polling meanwhile. Returns
/// (poses the bridge accepted, whether the peer's writer matched).
fn run_case(config: BridgeConfig, duration_s: f64) -> (usize, bool) {
    let peer_script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/wire_peer.py");
    let cyclone = format!(
        "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"vb\" multicast=\"true\"/></Interfaces>\
         </General><Discovery><Peers><Peer address=\"{HERE}\"/></Peers></Discovery></Domain></CycloneDDS>"
    );
    let setup = format!(
        "i=0; while ! ip link show vb >/dev/null 2>&1; do sleep 0.02; i=$((i+1)); [ $i -gt 250 ] && echo 'no vb' >&2 && exit 3; done; \
         ip link set lo up && ip addr add {PEER}/24 dev vb && ip link set vb up && \
         ip route add 224.0.0.0/4 dev vb && exec python3 \"$0\""
    );
    let peer = Command::new("unshare")
        .args(["-n", "sh", "-c", &setup])
        .arg(&peer_script)
        .env("CYCLONEDDS_URI", cyclone)
        .env("DURATION", duration_s.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Move the veth's far end only once the peer is in its own namespace.
    let ours = std::fs::read_link("/proc/self/ns/net").unwrap();
    let theirs = format!("/proc/{}/ns/net", peer.id());
    let deadline = Instant::now() + Duration::from_secs(5);
    while std::fs::read_link(&theirs).is_ok_and(|ns| ns == ours) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    ip(&format!("link add va type veth peer name vb netns {}", peer.id()));
    ip(&format!("addr add {HERE}/24 dev va"));
    ip("link set va up");
    let mut bridge = RosBridge::new(config).expect("bridge");
    let mut poses = 0;
    let end = Instant::now() + Duration::from_secs_f64(duration_s + 1.0);
    while Instant::now() < end {
        bridge.poll_inputs();
        if bridge.inputs_mut().base_pose.take().is_some() {
            poses += 1;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = peer.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "peer failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("{}")).unwrap();
    println!("peer: {report}, bridge accepted {poses} poses");
    assert!(report["written"].as_u64().unwrap() > 20, "{report}");
    // The veth pair went with the peer's namespace; wait until its name is free.
    let gone = Instant::now() + Duration::from_secs(5);
    while Command::new("ip")
        .args(["link", "show", "va"])
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .status()
        .unwrap()
        .success()
        && Instant::now() < gone
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    (poses, report["matched"].as_u64().unwrap() > 0)
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn a_peer_on_another_network_is_heard_only_when_configured() {
    if !recell_testkit::in_loopback_netns(
        "a_peer_on_another_network_is_heard_only_when_configured",
        "cyclonedds.domain",
    ) {
        return;
    }
    let loopback = IpAddr::V4(Ipv4Addr::LOCALHOST);
    // Every UDP socket the bridge opened is bound to loopback and filtered,
    // as the kernel reports them.
    {
        let bridge = RosBridge::new(BridgeConfig::default()).expect("bridge");
        let program = recell_ros::net::WireFilter::new(&[loopback], &[]).unwrap().program(true).len();
        let sockets = recell_ros::net::udp_sockets().unwrap();
        assert!(sockets.len() >= 4, "{sockets:?}");
        for s in &sockets {
            assert_eq!((s.device.as_deref(), s.filter_len), (Some("lo"), program), "{sockets:?}");
        }
        drop(bridge);
    }
    // Default: loopback only. Nothing of the peer gets in.
    let (poses, matched) = run_case(BridgeConfig::default(), 2.5);
    assert_eq!((poses, matched), (0, false), "the peer on the other network was heard with the default settings");
    // The veth's network configured: heard.
    let both = BridgeConfig { networks: vec![loopback, IpAddr::V4(HERE)], ..BridgeConfig::default() };
    let (poses, matched) = run_case(both.clone(), 2.5);
    assert!(poses > 0 && matched, "the peer was not heard on a configured interface ({poses} poses)");
    // An allow-list without the peer: not heard; with it: heard.
    let others = BridgeConfig { peers: vec![Ipv4Addr::new(10, 77, 0, 9)], ..both.clone() };
    let (poses, matched) = run_case(others, 2.5);
    assert_eq!((poses, matched), (0, false), "a peer missing from the allow-list was heard");
    let listed = BridgeConfig { peers: vec![PEER], ..both };
    let (poses, matched) = run_case(listed, 2.5);
    assert!(poses > 0 && matched, "a listed peer was not heard ({poses} poses)");
    println!("a_peer_on_another_network_is_heard_only_when_configured ok");
}
