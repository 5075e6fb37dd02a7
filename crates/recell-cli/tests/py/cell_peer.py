"""The robot and the operator's tracker of a cell, as a CycloneDDS participant
speaking ROS 2, for tests/ros_cell.rs: a kinematic TIAGo-like base that
integrates the /cmd_vel it receives and publishes its pose
(PoseWithCovarianceStamped on /robot_pose), an FR3 that publishes its joint
states and integrates the arm commands, and a body tracker publishing a
standing operator as a PoseArray of the 25 Kinect joints on /skeleton.
It also reads what recell publishes for ROS tools: /tf, /tf_static
(transient local, read after the fact), /diagnostics and
/recell/safety_markers.

The script injects faults on a time line (seconds after recell is
discovered): the skeleton stops between DROP_FROM and DROP_TO, the pose
estimate jumps by JUMP_DX from JUMP_AT on, and every input stops at
SILENT_AT. It prints one JSON line with what recell commanded in each
phase."""

import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "..", "recell-ros", "tests", "py"))
from cyclone_peer import (  # noqa: E402
    Float64MultiArray, Header, JointState, MarkerArray, Point, Pose, PoseArray, PoseWithCovarianceStamped,
    Quaternion, TFMessage, Twist, ros_default_qos, wait_matched)
from dataclasses import dataclass, field  # noqa: E402

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import sequence, uint8  # noqa: E402
from cyclonedds.qos import Policy, Qos  # noqa: E402
from cyclonedds.util import duration  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


class Outputs:
    """What recell publishes for ROS tools, as read here."""

    def __init__(self, dp, qos):
        self.tf = DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=qos)
        latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
                      Policy.Durability.TransientLocal)
        self.tf_static = DataReader(dp, Topic(dp, "rt/tf_static", TFMessage), qos=latched)
        self.diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray), qos=qos)
        self.markers = DataReader(dp, Topic(dp, "rt/recell/safety_markers", MarkerArray), qos=qos)
        self.frames, self.static_frames, self.namespaces = set(), set(), set()
        self.levels, self.stop_messages = {}, []
        self.counts = {"tf": 0, "diagnostics": 0, "markers": 0}

    def read(self):
        for m in self.tf.take(N=50):
            if isinstance(m, TFMessage):
                self.counts["tf"] += 1
                self.frames.update(t.header.frame_id + ">" + t.child_frame_id for t in m.transforms)
        for m in self.tf_static.take(N=5):
            if isinstance(m, TFMessage):
                self.static_frames.update(t.header.frame_id + ">" + t.child_frame_id for t in m.transforms)
        for m in self.diagnostics.take(N=50):
            if isinstance(m, DiagnosticArray):
                self.counts["diagnostics"] += 1
                for st in m.status:
                    self.levels[st.name] = max(self.levels.get(st.name, 0), st.level)
                    if st.level == 2 and st.name == "recell: SSM supervisor" and len(self.stop_messages) < 5:
                        self.stop_messages.append(st.message)
        for m in self.markers.take(N=50):
            if isinstance(m, MarkerArray):
                self.counts["markers"] += 1
                self.namespaces.update(mk.ns for mk in m.markers)

    def json(self):
        return {"output_counts": self.counts, "frames": sorted(self.frames), "static_frames": sorted(self.static_frames),
                "namespaces": sorted(self.namespaces), "levels": self.levels, "stop_messages": self.stop_messages}


DROP_FROM, DROP_TO = 1.5, 3.0
JUMP_AT, JUMP_DX = 9.0, 0.5
SILENT_AT, END = 12.0, 13.5
FR3_HOME = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]
# A standing operator at (0, -1.1) facing +y: Kinect joint heights (m).
SKELETON = [(0.0, 0.0, 0.95), (0.0, 0.0, 1.2), (0.0, 0.0, 1.5), (0.0, 0.0, 1.62),
            (-0.18, 0.0, 1.42), (-0.22, 0.0, 1.15), (-0.24, 0.0, 0.9), (-0.24, 0.0, 0.82),
            (0.18, 0.0, 1.42), (0.22, 0.0, 1.15), (0.24, 0.0, 0.9), (0.24, 0.0, 0.82),
            (-0.1, 0.0, 0.92), (-0.1, 0.0, 0.5), (-0.1, 0.0, 0.08), (-0.1, 0.05, 0.02),
            (0.1, 0.0, 0.92), (0.1, 0.0, 0.5), (0.1, 0.0, 0.08), (0.1, 0.05, 0.02),
            (0.0, 0.0, 1.42), (-0.24, 0.0, 0.75), (-0.22, 0.03, 0.82), (0.24, 0.0, 0.75), (0.22, 0.03, 0.82)]


def main():
    qos = ros_default_qos()
    dp = DomainParticipant(0)
    pose_w = DataWriter(dp, Topic(dp, "rt/robot_pose", PoseWithCovarianceStamped), qos=qos)
    joints_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=qos)
    skel_w = DataWriter(dp, Topic(dp, "rt/skeleton", PoseArray), qos=qos)
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos)
    arm_r = DataReader(dp, Topic(dp, "rt/arm_velocity_controller/commands", Float64MultiArray), qos=qos)
    outputs = Outputs(dp, qos)
    if not wait_matched([pose_w, skel_w], [cmd_r], 30.0):
        return 1

    x, y, th = 0.0, 1.25, -math.pi / 2
    q = list(FR3_HOME)
    v = w = 0.0
    t0 = time.perf_counter()
    last = t0
    phases = {"normal": [], "dropout": [], "jump": [], "silent": []}
    arm_commands = 0
    next_pose = next_skel = 0.0
    while True:
        now = time.perf_counter()
        t = now - t0
        if t > END:
            break
        dt = now - last
        last = now
        for s in cmd_r.take(N=50):
            if not isinstance(s, Twist):
                continue
            v, w = s.linear.x, s.angular.z
            phase = ("silent" if t >= SILENT_AT + 0.5 else "jump" if JUMP_AT + 0.2 <= t < JUMP_AT + 1.8
                     else "dropout" if DROP_FROM + 0.4 <= t < DROP_TO else "normal" if t < DROP_FROM else None)
            if phase:
                phases[phase].append((t, v, w))
        outputs.read()
        for a in arm_r.take(N=50):
            if isinstance(a, Float64MultiArray) and len(a.data) == 7:
                arm_commands += 1
                q = [qi + d * dt for qi, d in zip(q, a.data)]
        if t >= SILENT_AT:
            v = w = 0.0
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        if t < SILENT_AT and t >= next_pose:
            next_pose = t + 0.02
            m = PoseWithCovarianceStamped()
            m.header.frame_id = "map"
            m.pose.pose.position = Point(x=x + (JUMP_DX if t >= JUMP_AT else 0.0), y=y, z=0.0)
            m.pose.pose.orientation = Quaternion(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
            pose_w.write(m)
            joints_w.write(JointState(name=["fr3_joint%d" % (i + 1) for i in range(7)], position=q,
                                      velocity=[0.0] * 7, effort=[0.0] * 7))
        if t < SILENT_AT and t >= next_skel and not (DROP_FROM <= t < DROP_TO):
            next_skel = t + 1.0 / 30.0
            poses = [Pose(position=Point(x=px, y=-1.1 + py, z=pz), orientation=Quaternion())
                     for (px, py, pz) in SKELETON]
            skel_w.write(PoseArray(header=Header(frame_id="world"), poses=poses))
        time.sleep(0.002)

    def moving(cmds):
        return sum(1 for _, v, w in cmds if abs(v) > 1e-6 or abs(w) > 1e-6)
    outputs.read()
    print(json.dumps({
        **outputs.json(),
        "travelled_m": math.hypot(x, y - 1.25),
        "final_pose": [x, y, th],
        "normal": len(phases["normal"]), "normal_moving": moving(phases["normal"]),
        "dropout": len(phases["dropout"]), "dropout_moving": moving(phases["dropout"]),
        "jump": len(phases["jump"]), "jump_moving": moving(phases["jump"]),
        "silent": len(phases["silent"]), "silent_moving": moving(phases["silent"]),
        "arm_commands": arm_commands,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
