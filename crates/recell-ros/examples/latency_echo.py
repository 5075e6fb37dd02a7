"""The baseline of the latency bench (examples/latency.rs): a CycloneDDS
participant in Python that does what recell's bridge does there, answering
each base pose on rt/robot_pose with a rt/cmd_vel echoing its position.x,
from a listener called as each pose arrives. Runs until killed."""

import os
import sys
import time

from cyclonedds.core import Listener
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "py"))
from cyclone_peer import PoseWithCovarianceStamped, Twist, Vector3, ros_default_qos  # noqa: E402


def main():
    qos = ros_default_qos()
    dp = DomainParticipant(0)
    cmd_w = DataWriter(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos)

    def on_data(reader):
        for s in reader.take(N=64):
            if isinstance(s, PoseWithCovarianceStamped):
                cmd_w.write(Twist(linear=Vector3(x=s.pose.pose.position.x)))

    # Kept: a reader that is garbage-collected leaves the graph.
    reader = DataReader(dp, Topic(dp, "rt/robot_pose", PoseWithCovarianceStamped), qos=qos,
                        listener=Listener(on_data_available=on_data))
    while reader is not None:
        time.sleep(1.0)


if __name__ == "__main__":
    sys.exit(main())
