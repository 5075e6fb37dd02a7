"""A CycloneDDS participant playing a mobile manipulator's localisation and
an Azure Kinect body tracker with their drivers' own type and topic names,
as the peer of tests/pose_body_profiles.rs.

SCENE names a JSON file the test writes: the arm's joint positions
("joints"), the base pose ("pose": x, y, yaw in the map frame), and the
bodies the tracker sees ("bodies": id and the 32 joints in
depth_camera_link, metres).

Throughout it publishes /joint_states at 100 Hz, and from BODIES_AT seconds
on the Azure Kinect ROS driver's /body_tracking_data (MarkerArray, one
SPHERE per joint, id = body * 100 + joint, frame depth_camera_link,
lifetime 0.25 s) at 30 Hz.

PROFILE=amcl: Nav2 AMCL's /amcl_pose (reliable, transient local, depth 1),
written once at the start and once more at AMCL_AGAIN seconds (the peer's
base does not move, so AMCL has nothing else to update).

PROFILE=tf: /tf with map -> odom at 2 Hz (AMCL re-sends it) and
odom -> base_link at 50 Hz (odometry), the base pose split between them;
odometry stops at ODOM_STOP seconds while map -> odom goes on.

With CAMERA set (a file of JPEG bytes; the scene's "camera_info" gives
the intrinsics), it also plays a RealSense driver with image_transport's
compressed transport: sensor_msgs/CompressedImage ("mono8; jpeg compressed
mono8") on /camera/color/image_raw/compressed and sensor_msgs/CameraInfo
on /camera/color/camera_info, both best effort at 5 Hz.

It reads /cmd_vel, the arm commands and recell's /tf, and prints one JSON
line: per half-second slot, how many arm and base commands were non-zero,
and the latest world -> base_link and world -> operator_* transforms."""

import json
import math
import os
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, os.path.dirname(__file__))
from cyclone_peer import (CameraInfo, CompressedImage, Duration, Float64MultiArray, Header, JointState, Marker, MarkerArray,  # noqa: E402
                          Point, Pose, PoseWithCovarianceStamped, Quaternion, TFMessage, Time, Transform,
                          TransformStamped, Twist, Vector3, ros_default_qos, wait_matched)


def stamp(t):
    return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))


def yaw_quaternion(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def transform(parent, child, x, y, yaw, t):
    return TransformStamped(header=Header(stamp=stamp(t), frame_id=parent), child_frame_id=child,
                            transform=Transform(translation=Vector3(x=x, y=y, z=0.0), rotation=yaw_quaternion(yaw)))


def body_markers(bodies, t):
    markers = []
    for body in bodies:
        for j, (x, y, z) in enumerate(body["joints"]):
            markers.append(Marker(header=Header(stamp=stamp(t), frame_id="depth_camera_link"),
                                  id=body["id"] * 100 + j, type=2, action=0,
                                  pose=Pose(position=Point(x=x, y=y, z=z)),
                                  scale=Vector3(x=0.05, y=0.05, z=0.05),
                                  lifetime=Duration(sec=0, nanosec=250000000)))
    return MarkerArray(markers=markers)


def main():
    profile = os.environ["PROFILE"]
    duration_s = float(os.environ.get("DURATION", "6"))
    bodies_at = float(os.environ.get("BODIES_AT", "0"))
    odom_stop = float(os.environ.get("ODOM_STOP", "1e9"))
    amcl_again = float(os.environ.get("AMCL_AGAIN", "1e9"))
    with open(os.environ["SCENE"]) as f:
        scene = json.load(f)
    qos = ros_default_qos()
    latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
                  Policy.Durability.TransientLocal)
    dp = DomainParticipant(0)
    joints_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=qos)
    bodies_w = DataWriter(dp, Topic(dp, "rt/body_tracking_data", MarkerArray),
                          qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1)))
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos)
    arm_r = DataReader(dp, Topic(dp, "rt/arm_velocity_controller/commands", Float64MultiArray), qos=qos)
    tf_r = DataReader(dp, Topic(dp, "rt/tf", TFMessage), qos=Qos(
        Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100)))
    writers = [joints_w, bodies_w]
    if profile == "amcl":
        pose_w = DataWriter(dp, Topic(dp, "rt/amcl_pose", PoseWithCovarianceStamped), qos=latched)
        writers.append(pose_w)
    else:
        tf_w = DataWriter(dp, Topic(dp, "rt/tf", TFMessage),
                          qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100)))
        writers.append(tf_w)
    camera = os.environ.get("CAMERA")
    if camera:
        sensor_qos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), Policy.Durability.Volatile)
        image_w = DataWriter(dp, Topic(dp, "rt/camera/color/image_raw/compressed", CompressedImage), qos=sensor_qos)
        info_w = DataWriter(dp, Topic(dp, "rt/camera/color/camera_info", CameraInfo), qos=sensor_qos)
        with open(camera, "rb") as f:
            jpeg = list(f.read())
        ci = scene["camera_info"]
        info = CameraInfo(header=Header(frame_id="camera_color_optical_frame"), height=ci["height"],
                          width=ci["width"], distortion_model="plumb_bob", d=ci["d"], k=ci["k"],
                          r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                          p=[ci["k"][0], 0.0, ci["k"][2], 0.0, 0.0, ci["k"][4], ci["k"][5], 0.0, 0.0, 0.0, 1.0, 0.0])
        writers += [image_w, info_w]
    next_camera = 0.0
    if not wait_matched(writers, [cmd_r, arm_r, tf_r], 20.0):
        return 1
    x, y, yaw = scene["pose"]
    # The odometry frame: 1 m along x and 0.3 rad from the map; the base
    # pose in it is what makes up the map pose.
    ox, oy, oyaw = 1.0, 0.0, 0.3
    dx, dy = x - ox, y - oy
    bx = math.cos(-oyaw) * dx - math.sin(-oyaw) * dy
    by = math.sin(-oyaw) * dx + math.cos(-oyaw) * dy
    byaw = yaw - oyaw
    start = time.time()
    if profile == "amcl":
        pose = PoseWithCovarianceStamped(header=Header(stamp=stamp(start), frame_id="map"))
        pose.pose.pose = Pose(position=Point(x=x, y=y, z=0.0), orientation=yaw_quaternion(yaw))
        pose_w.write(pose)
    slots = {}
    again = False
    latest = {}
    next_bodies = next_map = next_odom = start
    while time.time() - start < duration_s:
        now = time.time()
        t = now - start
        joints_w.write(JointState(header=Header(stamp=stamp(now)), name=[], position=scene["joints"],
                                  velocity=[0.0] * len(scene["joints"])))
        if t >= bodies_at and now >= next_bodies:
            bodies_w.write(body_markers(scene["bodies"], now))
            next_bodies = now + 1.0 / 30.0
        if camera and now >= next_camera:
            info.header.stamp = stamp(now)
            info_w.write(info)
            image_w.write(CompressedImage(header=Header(stamp=stamp(now), frame_id="camera_color_optical_frame"),
                                          format="mono8; jpeg compressed mono8", data=jpeg))
            next_camera = now + 0.2
        if profile == "amcl" and t >= amcl_again and not again:
            pose.header.stamp = stamp(now)
            pose_w.write(pose)
            again = True
        if profile == "tf":
            if now >= next_map:
                tf_w.write(TFMessage(transforms=[transform("map", "odom", ox, oy, oyaw, now)]))
                next_map = now + 0.5
            if t < odom_stop and now >= next_odom:
                tf_w.write(TFMessage(transforms=[transform("odom", "base_link", bx, by, byaw, now)]))
                next_odom = now + 0.02
        slot = slots.setdefault(str(int(t * 2) / 2.0), {"arm": 0, "arm_moving": 0, "base": 0, "base_moving": 0})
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
                    if tr.header.frame_id == "world" and (tr.child_frame_id == "base_link"
                                                          or tr.child_frame_id.startswith("operator_")):
                        v = tr.transform.translation
                        latest[tr.child_frame_id] = [v.x, v.y, v.z]
        time.sleep(0.01)
    print(json.dumps({"slots": slots, "frames": latest}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
