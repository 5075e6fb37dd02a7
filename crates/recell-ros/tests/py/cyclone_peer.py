"""A CycloneDDS participant speaking ROS 2 (the types and topic names rmw
uses), as the peer of recell's bridge in tests/cyclonedds_interop.rs.

It publishes base poses (geometry_msgs/PoseWithCovarianceStamped on
rt/robot_pose) carrying a sequence number in position.x, an oversized
JointState, then stops publishing; it listens on rt/cmd_vel and
rt/arm_velocity_controller/commands and prints one JSON line with what it saw:
echo latencies (recell answers pose x with cmd_vel linear.x = x), zero
commands after the poses stopped, and the arm commands."""

import json
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class PoseWithCovarianceStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"):
    header: Header = field(default_factory=Header)
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension] = field(default_factory=list)
    data_offset: uint32 = 0


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout = field(default_factory=MultiArrayLayout)
    data: sequence[float64] = field(default_factory=list)


@dataclass
class PoseArray(IdlStruct, typename="geometry_msgs::msg::dds_::PoseArray_"):
    header: Header = field(default_factory=Header)
    poses: sequence[Pose] = field(default_factory=list)


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
class ColorRGBA(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
    r: float32 = 0.0
    g: float32 = 0.0
    b: float32 = 0.0
    a: float32 = 0.0


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header = field(default_factory=Header)
    format: str = ""
    data: sequence[uint8] = field(default_factory=list)


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: uint32 = 0
    y_offset: uint32 = 0
    height: uint32 = 0
    width: uint32 = 0
    do_rectify: bool = False


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    distortion_model: str = ""
    d: sequence[float64] = field(default_factory=list)
    k: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    r: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    p: array[float64, 12] = field(default_factory=lambda: [0.0] * 12)
    binning_x: uint32 = 0
    binning_y: uint32 = 0
    roi: RegionOfInterest = field(default_factory=RegionOfInterest)


@dataclass
class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
    u: float32 = 0.0
    v: float32 = 0.0


@dataclass
class MeshFile(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
    filename: str = ""
    data: sequence[uint8] = field(default_factory=list)


@dataclass
class Marker(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
    header: Header = field(default_factory=Header)
    ns: str = ""
    id: int32 = 0
    type: int32 = 0
    action: int32 = 0
    pose: Pose = field(default_factory=Pose)
    scale: Vector3 = field(default_factory=Vector3)
    color: ColorRGBA = field(default_factory=ColorRGBA)
    lifetime: Duration = field(default_factory=Duration)
    frame_locked: bool = False
    points: sequence[Point] = field(default_factory=list)
    colors: sequence[ColorRGBA] = field(default_factory=list)
    texture_resource: str = ""
    texture: CompressedImage = field(default_factory=CompressedImage)
    uv_coordinates: sequence[UVCoordinate] = field(default_factory=list)
    text: str = ""
    mesh_resource: str = ""
    mesh_file: MeshFile = field(default_factory=MeshFile)
    mesh_use_embedded_materials: bool = False


@dataclass
class MarkerArray(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
    markers: sequence[Marker] = field(default_factory=list)


def ros_default_qos():
    """The ROS 2 default profile: reliable, keep-last 10, volatile."""
    return Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10),
               Policy.Durability.Volatile)


def wait_matched(writers, readers, timeout_s):
    """Waits until every writer and reader has matched the recell node;
    False (after printing the error line the tests read) on timeout."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if all(w.get_publication_matched_status().current_count > 0 for w in writers) and \
                all(r.get_subscription_matched_status().current_count > 0 for r in readers):
            return True
        time.sleep(0.05)
    print(json.dumps({"error": "recell node not discovered"}))
    return False


def main():
    n_poses = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    rate = 100.0
    qos = ros_default_qos()
    dp = DomainParticipant(0)
    pose_w = DataWriter(dp, Topic(dp, "rt/robot_pose", PoseWithCovarianceStamped), qos=qos)
    joints_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=qos)
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos)
    arm_r = DataReader(dp, Topic(dp, "rt/arm_velocity_controller/commands", Float64MultiArray), qos=qos)

    # Wait for discovery of the recell node in both directions.
    if not wait_matched([pose_w], [cmd_r], 20.0):
        return 1

    sent = {}
    latencies = []
    arm = []
    nonzero_after_stop = 0
    zeros_after_stop = 0

    def drain(after_stop):
        nonlocal nonzero_after_stop, zeros_after_stop
        now = time.perf_counter()
        for s in cmd_r.take(N=100):
            if not isinstance(s, Twist):
                continue
            x = s.linear.x
            if after_stop:
                if x == 0.0 and s.angular.z == 0.0:
                    zeros_after_stop += 1
                else:
                    nonzero_after_stop += 1
            seq = int(round(x))
            if x > 0 and seq in sent and seq not in [l[0] for l in latencies[-5:]]:
                latencies.append((seq, now - sent.pop(seq)))
        for a in arm_r.take(N=100):
            if isinstance(a, Float64MultiArray):
                arm.append(list(a.data))

    period = 1.0 / rate
    t_next = time.perf_counter()
    for k in range(1, n_poses + 1):
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        msg.pose.pose.position.x = float(k)
        sent[k] = time.perf_counter()
        pose_w.write(msg)
        if k == n_poses // 2:
            # Oversized: 1000 joints, more than the bridge accepts.
            joints_w.write(JointState(name=["j%d" % i for i in range(1000)], position=[0.0] * 1000))
        t_next += period
        while time.perf_counter() < t_next:
            drain(False)
            time.sleep(0.0005)
    # Stop publishing poses: after the staleness limit recell must send zeros.
    t_end = time.perf_counter() + 1.0
    time.sleep(0.3)
    drain(False)
    while time.perf_counter() < t_end:
        drain(True)
        time.sleep(0.005)
    lat = sorted(l for _, l in latencies)
    def q(p):
        return lat[min(len(lat) - 1, int(p * len(lat)))] if lat else None
    print(json.dumps({
        "sent": n_poses,
        "echoed": len(lat),
        "latency_p50_s": q(0.50),
        "latency_p99_s": q(0.99),
        "zeros_after_stop": zeros_after_stop,
        "nonzero_after_stop": nonzero_after_stop,
        "arm_commands": len(arm),
        "arm_first": arm[0] if arm else None,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
