"""A CycloneDDS participant on another network, as the peer of
tests/wire_interfaces.rs: it runs in its own network namespace, reaches the
recell host over a veth pair, and announces itself to it by unicast (so it
needs no multicast route across). It publishes base poses
(geometry_msgs/PoseWithCovarianceStamped on rt/robot_pose) for DURATION
seconds and prints one JSON line: how many it wrote, and whether its writer
ever matched a reader (which needs recell to have heard its discovery)."""

import json
import os
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

sys.path.insert(0, os.path.dirname(__file__))
from cyclone_peer import PoseWithCovarianceStamped, ros_default_qos  # noqa: E402


def main():
    duration_s = float(os.environ.get("DURATION", "3"))
    dp = DomainParticipant(0)
    writer = DataWriter(dp, Topic(dp, "rt/robot_pose", PoseWithCovarianceStamped), qos=ros_default_qos())
    written = 0
    matched = 0
    end = time.time() + duration_s
    while time.time() < end:
        matched = max(matched, writer.get_publication_matched_status().current_count)
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        msg.pose.pose.position.x = 1.0 + written
        writer.write(msg)
        written += 1
        time.sleep(0.02)
    print(json.dumps({"written": written, "matched": matched}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
