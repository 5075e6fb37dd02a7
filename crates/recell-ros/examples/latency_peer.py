"""The CycloneDDS peer of the latency bench (examples/latency.rs).

It publishes N base poses (geometry_msgs/PoseWithCovarianceStamped on
rt/robot_pose) at RATE Hz, each carrying its sequence number in
position.x, and times, in a listener called as each sample arrives, the
first command on rt/cmd_vel whose linear.x echoes it. Prints one JSON line:
the latencies in seconds, in send order (null for a pose never answered)."""

import json
import os
import sys
import threading
import time

from cyclonedds.core import Listener
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "py"))
from cyclone_peer import PoseWithCovarianceStamped, Twist, ros_default_qos, wait_matched  # noqa: E402


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
    rate = float(sys.argv[2]) if len(sys.argv) > 2 else 500.0
    sent = [None] * (n + 1)
    latency = [None] * (n + 1)
    lock = threading.Lock()

    def on_data(reader):
        now = time.perf_counter()
        for s in reader.take(N=64):
            if not isinstance(s, Twist):
                continue
            k = int(round(s.linear.x))
            with lock:
                if 0 < k <= n and sent[k] is not None and latency[k] is None:
                    latency[k] = now - sent[k]

    qos = ros_default_qos()
    dp = DomainParticipant(0)
    pose_w = DataWriter(dp, Topic(dp, "rt/robot_pose", PoseWithCovarianceStamped), qos=qos)
    cmd_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist), qos=qos, listener=Listener(on_data_available=on_data))
    if not wait_matched([pose_w], [cmd_r], 20.0):
        return 1
    time.sleep(0.3)
    period = 1.0 / rate
    t_next = time.perf_counter()
    for k in range(1, n + 1):
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        msg.pose.pose.position.x = float(k)
        with lock:
            sent[k] = time.perf_counter()
        pose_w.write(msg)
        t_next += period
        pause = t_next - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
    time.sleep(0.3)
    with lock:
        print(json.dumps({"rate_hz": rate, "latency_s": latency[1:]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
