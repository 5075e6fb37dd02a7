"""A CycloneDDS participant playing a ROS4HRI (REP 155) body tracker, as
hri_fullbody and hri_body_detect publish, with one robot_state_publisher
per body on human_description's URDF (urdf/human-tpl.xacro); the peer of
tests/ros4hri_profile.rs.

SCENE names a JSON file the test writes: the arm's joint positions
("joints"), the base pose ("pose": x, y, yaw), the camera's frame
("camera_frame"), the bodies' height ("height_m") and the bodies ("bodies":
"id", "camera_from_body" as x, y, z, qx, qy, qz, qw, and "elbow_rad", the
left elbow's angle).

It publishes /robot_pose at 50 Hz and /joint_states at 100 Hz, and as the
tracker, at 30 Hz: the ids on /humans/bodies/tracked
(hri_msgs/msg/IdsList, reliable, volatile, depth 1) and per body
body_<id> on /tf in the camera's frame. As each body's
robot_state_publisher: the URDF's revolute joints on /tf at 30 Hz, its
fixed joints (torso, head, wrists, ankles) once, at the start, on
/tf_static from a writer of its own (reliable, transient local, depth 1),
before recell is discovered.

At DROP_AT seconds the first body's id leaves the tracked list (its frames
go on); at EMPTY_AT the list is empty and every frame stops.

It reads /cmd_vel, the arm commands and recell's /tf, and prints one JSON
line: per half-second slot, how many arm and base commands came and were
non-zero, and the latest world -> operator_* translations."""

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import sequence
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, os.path.dirname(__file__))
from cyclone_peer import (Float64MultiArray, Header, JointState, Point, Pose, PoseWithCovarianceStamped,  # noqa: E402
                          Quaternion, TFMessage, Time, Transform, TransformStamped, Twist, Vector3,
                          ros_default_qos, wait_matched)


@dataclass
class IdsList(IdlStruct, typename="hri_msgs::msg::dds_::IdsList_"):
    header: Header = field(default_factory=Header)
    ids: sequence[str] = field(default_factory=list)


def stamp(t):
    return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))


def transform(parent, child, xyz, q, t):
    return TransformStamped(header=Header(stamp=stamp(t), frame_id=parent), child_frame_id=child,
                            transform=Transform(translation=Vector3(x=xyz[0], y=xyz[1], z=xyz[2]),
                                                rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))


IDENTITY = (0.0, 0.0, 0.0, 1.0)


def urdf_joints(height_m, elbow_rad):
    """human-tpl.xacro's joints as (parent, child, xyz, rotation, fixed), at
    the given left elbow angle and every other joint at zero."""
    u = height_m / 7.5
    head_r, neck, neck_shoulder = u / 2, u * 0.25, u * 0.8
    upper_arm, forearm, torso = u * 1.6, u, u * 2.75
    waist, thigh, tibia = u * 1.2, u * 1.5, u * 2.0
    joints = [
        ("body", "waist", (0, 0, 0), IDENTITY, False),
        ("waist", "torso", (0, 0, torso), IDENTITY, True),
        ("torso", "r_head", (0, 0, neck), IDENTITY, False),
        ("r_head", "y_head", (0, 0, 0), IDENTITY, False),
        ("y_head", "p_head", (0, 0, 0), IDENTITY, False),
        ("p_head", "head", (head_r / 2, 0, head_r), IDENTITY, True),
    ]
    for side, reflect in (("l", 1.0), ("r", -1.0)):
        angle = elbow_rad if side == "l" else 0.0
        # The elbow's axis is "0 -1 0": a rotation by angle about -y.
        elbow_q = (0.0, -math.sin(angle / 2), 0.0, math.cos(angle / 2))
        joints += [
            ("torso", side + "_y_shoulder", (0, reflect * neck_shoulder, 0), IDENTITY, False),
            (side + "_y_shoulder", side + "_p_shoulder", (0, 0, 0), IDENTITY, False),
            (side + "_p_shoulder", side + "_shoulder", (0, 0, 0), IDENTITY, False),
            (side + "_shoulder", side + "_elbow", (0, 0, -upper_arm), elbow_q, False),
            (side + "_elbow", side + "_wrist", (0, 0, -forearm), IDENTITY, True),
            ("body", side + "_y_hip", (0, reflect * waist / 2, 0), IDENTITY, False),
            (side + "_y_hip", side + "_p_hip", (0, 0, 0), IDENTITY, False),
            (side + "_p_hip", side + "_hip", (0, 0, 0), IDENTITY, False),
            (side + "_hip", side + "_knee", (0, 0, -thigh), IDENTITY, False),
            (side + "_knee", side + "_ankle", (0, 0, -tibia), IDENTITY, True),
        ]
    return joints


def body_links(body, height_m, fixed, t):
    """What the body's robot_state_publisher sends: its moving (or fixed) joints."""
    i = body["id"]
    return TFMessage(transforms=[transform(f"{p}_{i}", f"{c}_{i}", xyz, q, t)
                                 for p, c, xyz, q, is_fixed in urdf_joints(height_m, body["elbow_rad"])
                                 if is_fixed == fixed])


def main():
    duration_s = float(os.environ.get("DURATION", "8"))
    drop_at = float(os.environ.get("DROP_AT", "1e9"))
    empty_at = float(os.environ.get("EMPTY_AT", "1e9"))
    with open(os.environ["SCENE"]) as f:
        scene = json.load(f)
    camera, height, bodies = scene["camera_frame"], scene["height_m"], scene["bodies"]
    qos = ros_default_qos()
    dp = DomainParticipant(0)
    reliable = Policy.Reliability.Reliable(duration(seconds=1))
    # Each robot_state_publisher's static broadcaster, written before recell is there.
    static_ws = []
    for body in bodies:
        w = DataWriter(dp, Topic(dp, "rt/tf_static", TFMessage),
                       qos=Qos(reliable, Policy.History.KeepLast(1), Policy.Durability.TransientLocal))
        w.write(body_links(body, height, True, time.time()))
        static_ws.append(w)
    pose_w = DataWriter(dp, Topic(dp, "rt/robot_pose", PoseWithCovarianceStamped), qos=qos)
    joints_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=qos)
    ids_w = DataWriter(dp, Topic(dp, "rt/humans/bodies/tracked", IdsList), qos=Qos(reliable, Policy.History.KeepLast(1)))
    tf_w = DataWriter(dp, Topic(dp, "rt/tf", TFMessage), qos=Qos(reliable, Policy.History.KeepLast(100)))
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos)
    arm_r = DataReader(dp, Topic(dp, "rt/arm_velocity_controller/commands", Float64MultiArray), qos=qos)
    tf_r = DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=Qos(reliable, Policy.History.KeepLast(100)))
    if not wait_matched([pose_w, joints_w, ids_w, tf_w] + static_ws, [cmd_r, arm_r, tf_r], 20.0):
        return 1
    x, y, yaw = scene["pose"]
    pose = PoseWithCovarianceStamped(header=Header(frame_id="map"))
    pose.pose.pose = Pose(position=Point(x=x, y=y, z=0.0),
                          orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
    slots = {}
    start = time.time()
    next_pose = next_bodies = start
    while time.time() - start < duration_s:
        now = time.time()
        t = now - start
        joints_w.write(JointState(header=Header(stamp=stamp(now)), name=[], position=scene["joints"],
                                  velocity=[0.0] * len(scene["joints"])))
        if now >= next_pose:
            pose.header.stamp = stamp(now)
            pose_w.write(pose)
            next_pose = now + 0.02
        if t < empty_at and now >= next_bodies:
            listed = [b["id"] for k, b in enumerate(bodies) if k > 0 or t < drop_at]
            ids_w.write(IdsList(header=Header(stamp=stamp(now), frame_id=camera), ids=listed))
            for body in bodies:
                c = body["camera_from_body"]
                tf_w.write(TFMessage(transforms=[transform(camera, "body_" + body["id"], c[:3], c[3:], now)]))
                tf_w.write(body_links(body, height, False, now))
            next_bodies = now + 1.0 / 30.0
        slot = slots.setdefault(str(int(t * 2) / 2.0),
                                {"arm": 0, "arm_moving": 0, "base": 0, "base_moving": 0, "operator": {}})
        for a in arm_r.take(N=100):
            if isinstance(a, Float64MultiArray):
                slot["arm"] += 1
                slot["arm_moving"] += int(any(v != 0.0 for v in a.data))
        for c in cmd_r.take(N=100):
            if isinstance(c, Twist):
                slot["base"] += 1
                slot["base_moving"] += int(c.linear.x != 0.0 or c.angular.z != 0.0)
        for m in tf_r.take(N=100):
            if isinstance(m, TFMessage):
                for tr in m.transforms:
                    if tr.header.frame_id == "world" and tr.child_frame_id.startswith("operator_"):
                        v = tr.transform.translation
                        slot["operator"][tr.child_frame_id] = [v.x, v.y, v.z]
        time.sleep(0.005)
    print(json.dumps({"slots": slots}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
