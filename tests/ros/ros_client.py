"""The test side of the ROS 2 bridge tests: a ROS node run with ``.venv-ros/bin/python``.

It waits until the node under test subscribes ``/hrclab/human_action`` (discovery), publishes the
given messages in order, collects what arrives on ``/hrclab/robot_action`` and ``/hrclab/plan``
and prints one JSON line per received message, then a summary line; exit 0 when every ``--expect
TOPIC=N`` was met within ``--timeout`` seconds, 1 otherwise (3 if the node never subscribed).

    python ros_client.py --send '["{\\"action\\": \\"good\\"}"]' --expect robot_action=1
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--send", default="[]", help="JSON list of the strings to publish, in order")
    ap.add_argument("--expect", action="append", default=[], help="TOPIC=N: wait for N messages on TOPIC")
    ap.add_argument("--duration", type=float, default=0.0, help="collect at least this long after sending")
    ap.add_argument("--timeout", type=float, default=20.0)
    ap.add_argument(
        "--set-params", default="", help="NODE=JSON object: set these parameters first (atomically)"
    )
    opts = ap.parse_args(argv)
    to_send = json.loads(opts.send)
    expect = {k: int(v) for k, v in (e.split("=", 1) for e in opts.expect)}

    import rclpy  # heavy optional import
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # heavy optional import
    from std_msgs.msg import String  # heavy optional import

    t0 = time.monotonic()
    rclpy.init()
    node = rclpy.create_node("hrclab_test_client")
    sub_qos = QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    pub_qos = QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    got: dict[str, list] = {"robot_action": [], "plan": []}

    def collector(name: str):
        def cb(msg) -> None:
            got[name].append(msg.data)
            print(
                json.dumps({"topic": name, "data": msg.data, "t": round(time.monotonic() - t0, 3)}),
                flush=True,
            )

        return cb

    for name in got:
        node.create_subscription(String, f"/hrclab/{name}", collector(name), sub_qos)
    pub = node.create_publisher(String, "/hrclab/human_action", pub_qos)
    deadline = t0 + opts.timeout
    code = 0
    try:
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        discovered = time.monotonic() - t0
        if pub.get_subscription_count() == 0:
            print(
                json.dumps({"summary": {"error": "the node never subscribed", "waited": discovered}}),
                flush=True,
            )
            return 3
        if opts.set_params:
            target, values = opts.set_params.split("=", 1)
            result = _set_params(node, target, json.loads(values), deadline)
            print(json.dumps({"set_params": result}), flush=True)
        for text in to_send:
            msg = String()
            msg.data = text
            pub.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.01)
        sent = time.monotonic()

        def met() -> bool:
            return (
                all(len(got[k]) >= n for k, n in expect.items()) and time.monotonic() - sent >= opts.duration
            )

        while not met() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        code = 0 if met() else 1
        summary = {
            "discovery_s": round(discovered, 3),
            "replies_s": round(time.monotonic() - sent, 3),
            "counts": {k: len(v) for k, v in got.items()},
            "met": code == 0,
        }
        print(json.dumps({"summary": summary}), flush=True)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return code


def _set_params(node, target: str, values: dict, deadline: float) -> dict:
    """Set ``values`` on node ``target`` in one atomic call; ``{"successful": ..., "reason": ...}``."""
    import rclpy  # heavy optional import
    from rclpy.parameter import Parameter  # heavy optional import
    from rclpy.parameter_client import AsyncParameterClient  # heavy optional import

    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=max(0.1, deadline - time.monotonic())):
        return {"successful": False, "reason": f"no parameter services of {target}"}
    future = client.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
    rclpy.spin_until_future_complete(node, future, timeout_sec=max(0.1, deadline - time.monotonic()))
    if future.result() is None:
        return {"successful": False, "reason": "no answer"}
    res = future.result().result
    return {"successful": bool(res.successful), "reason": res.reason}


if __name__ == "__main__":
    sys.exit(main())
