"""The robot of a cell standing at a station with its marker camera, as a
CycloneDDS participant speaking ROS 2, for tests/ros_cell.rs: a kinematic
base that integrates /cmd_vel from START (x, y, heading) and publishes its
pose on /robot_pose, an FR3 that publishes its joint states and integrates
the arm commands, a body tracker with a standing operator on /skeleton, and
a camera publishing the grey image in the file IMAGE (WIDTH x HEIGHT bytes,
rendered by the test) as sensor_msgs/Image (mono8, best effort, 5 Hz) on
/camera/color/image_raw, from CAMERA_FROM (seconds after recell is
discovered) on, and the operator's tablet: it reads the task shown on
/cell/operator_task, sends a bogus report ("D99") at 1 s, and reports each
task shown done on /cell/operator_done REPORT_AFTER seconds after it was
shown (not before REPORT_FROM). Runs for DURATION seconds and prints one
JSON line."""

import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "..", "recell-ros", "tests", "py"))
from cyclone_peer import (  # noqa: E402
    Float64MultiArray, Header, JointState, Point, Pose, PoseWithCovarianceStamped, Quaternion, Twist,
    ros_default_qos, wait_matched)
from cell_peer import FR3_HOME, SKELETON, PoseArray  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import sequence, uint8, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.qos import Policy, Qos  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = ""
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: sequence[uint8] = field(default_factory=list)


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


def main():
    x, y, th = (float(v) for v in os.environ["START"].split(","))
    width, height = int(os.environ["WIDTH"]), int(os.environ["HEIGHT"])
    with open(os.environ["IMAGE"], "rb") as f:
        pixels = f.read()
    assert len(pixels) == width * height, "image file size"
    camera_from, end = float(os.environ.get("CAMERA_FROM", "0")), float(os.environ.get("DURATION", "8"))
    report_from, report_after = float(os.environ.get("REPORT_FROM", "0")), float(os.environ.get("REPORT_AFTER", "1"))
    qos = ros_default_qos()
    sensor_qos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), Policy.Durability.Volatile)
    dp = DomainParticipant(0)
    pose_w = DataWriter(dp, Topic(dp, "rt/robot_pose", PoseWithCovarianceStamped), qos=qos)
    joints_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=qos)
    skel_w = DataWriter(dp, Topic(dp, "rt/skeleton", PoseArray), qos=qos)
    image_w = DataWriter(dp, Topic(dp, "rt/camera/color/image_raw", Image), qos=sensor_qos)
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos)
    arm_r = DataReader(dp, Topic(dp, "rt/arm_velocity_controller/commands", Float64MultiArray), qos=qos)
    shown_r = DataReader(dp, Topic(dp, "rt/cell/operator_task", String), qos=qos)
    done_w = DataWriter(dp, Topic(dp, "rt/cell/operator_done", String), qos=qos)
    if not wait_matched([pose_w, image_w, done_w], [cmd_r], 30.0):
        return 1

    image = Image(header=Header(frame_id="camera_color_optical_frame"), height=height, width=width,
                  encoding="mono8", step=width, data=pixels)
    q = list(FR3_HOME)
    v = w = 0.0
    t0 = time.perf_counter()
    last = t0
    next_pose = next_skel = next_image = 0.0
    images = arm_moving_before = arm_moving_after = 0
    shown, reported, bogus_sent = [], [], False
    report_due = None
    while True:
        now = time.perf_counter()
        t = now - t0
        if t > end:
            break
        dt = now - last
        last = now
        for s in cmd_r.take(N=50):
            if isinstance(s, Twist):
                v, w = s.linear.x, s.angular.z
        for a in arm_r.take(N=50):
            if isinstance(a, Float64MultiArray) and len(a.data) == 7:
                if any(abs(d) > 1e-6 for d in a.data):
                    if t < camera_from:
                        arm_moving_before += 1
                    else:
                        arm_moving_after += 1
                q = [qi + d * dt for qi, d in zip(q, a.data)]
        for m in shown_r.take(N=10):
            # An empty display: nothing for the operator to do now.
            if isinstance(m, String) and m.data and (not shown or shown[-1] != m.data):
                shown.append(m.data)
                report_due = max(t, report_from) + report_after
        if not bogus_sent and t >= 1.0:
            done_w.write(String(data="D99"))
            bogus_sent = True
        if report_due is not None and t >= report_due:
            done_w.write(String(data=shown[-1]))
            reported.append(shown[-1].split(":")[0])
            report_due = None
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += w * dt
        if t >= next_pose:
            next_pose = t + 0.02
            m = PoseWithCovarianceStamped()
            m.header.frame_id = "map"
            m.pose.pose.position = Point(x=x, y=y, z=0.0)
            m.pose.pose.orientation = Quaternion(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
            pose_w.write(m)
            joints_w.write(JointState(name=["fr3_joint%d" % (i + 1) for i in range(7)], position=q,
                                      velocity=[0.0] * 7, effort=[0.0] * 7))
        if t >= next_skel:
            next_skel = t + 1.0 / 30.0
            poses = [Pose(position=Point(x=px, y=-1.1 + py, z=pz), orientation=Quaternion())
                     for (px, py, pz) in SKELETON]
            skel_w.write(PoseArray(header=Header(frame_id="world"), poses=poses))
        if t >= camera_from and t >= next_image:
            next_image = t + 0.2
            image_w.write(image)
            images += 1
        time.sleep(0.002)

    print(json.dumps({"images": images, "final_pose": [x, y, th],
                      "arm_moving_before_camera": arm_moving_before, "arm_moving_after_camera": arm_moving_after,
                      "shown": shown, "reported": reported}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
