"""A CycloneDDS participant playing a real robot's drivers with their own
type and topic names, as the peer of tests/driver_profiles.rs.

PROFILE=ur: ur_robot_driver. It publishes /joint_states with the UR joint
names in a shuffled order (and a gripper joint besides), joint k of the
forward_velocity_controller's order at position k+1; reads
/forward_velocity_controller/commands and /cmd_vel as TwistStamped (Nav2 on
Jazzy). Phases: no robot or safety mode yet (the arm must get zeros), then
RUNNING and NORMAL on /io_and_status_controller/robot_mode and
/safety_mode (transient local, as the driver publishes them: the
controller echoes the positions, so the commands must be 1..6), then
safety mode PROTECTIVE_STOP (zeros again).

PROFILE=franka: franka_ros2 with a joint-group velocity controller named
by CONTROLLER. /franka/joint_states with fr3_joint1..7 shuffled (and a
finger joint); commands on /CONTROLLER/commands must be 1..7; /cmd_vel as
Twist.

Prints one JSON line with what each phase saw."""

import json
import os
import random
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int8, uint8
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, os.path.dirname(__file__))
from cyclone_peer import (Float64MultiArray, Header, JointState, Twist,  # noqa: E402
                          ros_default_qos, wait_matched)


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class RobotMode(IdlStruct, typename="ur_dashboard_msgs::msg::dds_::RobotMode_"):
    mode: int8 = 0


@dataclass
class SafetyMode(IdlStruct, typename="ur_dashboard_msgs::msg::dds_::SafetyMode_"):
    mode: uint8 = 0


UR_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
             "wrist_3_joint"]
FR3_JOINTS = ["fr3_joint%d" % i for i in range(1, 8)]


def main():
    profile = os.environ["PROFILE"]
    ur = profile == "ur"
    joints = UR_JOINTS if ur else FR3_JOINTS
    extra = "gripper_joint" if ur else "fr3_finger_joint1"
    controller = "forward_velocity_controller" if ur else os.environ["CONTROLLER"]
    qos = ros_default_qos()
    latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
                  Policy.Durability.TransientLocal)
    dp = DomainParticipant(0)
    js_topic = "rt/joint_states" if ur else "rt/franka/joint_states"
    joints_w = DataWriter(dp, Topic(dp, js_topic, JointState), qos=qos)
    arm_r = DataReader(dp, Topic(dp, "rt/%s/commands" % controller, Float64MultiArray), qos=qos)
    cmd_type = TwistStamped if ur else Twist
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", cmd_type), qos=qos)
    if ur:
        robot_w = DataWriter(dp, Topic(dp, "rt/io_and_status_controller/robot_mode", RobotMode), qos=latched)
        safety_w = DataWriter(dp, Topic(dp, "rt/io_and_status_controller/safety_mode", SafetyMode), qos=latched)
    if not wait_matched([joints_w], [arm_r, cmd_r], 20.0):
        return 1
    rng = random.Random(7)
    expected = [float(k + 1) for k in range(len(joints))]
    seen = {"commands": [], "twists": 0, "frame_ids": set()}

    def publish_joints():
        order = joints + [extra]
        rng.shuffle(order)
        positions = [expected[joints.index(n)] if n in joints else 42.0 for n in order]
        joints_w.write(JointState(name=order, position=positions, velocity=[0.0] * len(order)))

    def run(seconds, settle):
        """Publishes joint states at 100 Hz for `seconds`; returns the arm
        commands received after the first `settle` seconds."""
        got = []
        start = time.time()
        while time.time() - start < seconds:
            publish_joints()
            time.sleep(0.01)
            late = time.time() - start >= settle
            for a in arm_r.take(N=100):
                if isinstance(a, Float64MultiArray) and late:
                    got.append(list(a.data))
            for c in cmd_r.take(N=100):
                if isinstance(c, cmd_type):
                    seen["twists"] += 1
                    if ur:
                        seen["frame_ids"].add(c.header.frame_id)
        return got

    def summary(commands):
        return {
            "total": len(commands),
            "zero": sum(1 for c in commands if all(v == 0.0 for v in c)),
            "expected": sum(1 for c in commands if c == expected),
            "lengths": sorted({len(c) for c in commands}),
        }

    report = {}
    if ur:
        report["no_mode"] = summary(run(1.0, 0.2))
        robot_w.write(RobotMode(mode=7))
        safety_w.write(SafetyMode(mode=1))
        report["normal"] = summary(run(1.0, 0.3))
        safety_w.write(SafetyMode(mode=3))
        report["protective_stop"] = summary(run(1.0, 0.3))
    else:
        report["normal"] = summary(run(1.5, 0.3))
    report["twists"] = seen["twists"]
    report["frame_ids"] = sorted(seen["frame_ids"])
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
