"""The rclpy nodes of the bridge (run them with ``.venv-ros/bin/hrclab ros camelot|room``).

rclpy is imported inside the functions (``# heavy optional import``): this module imports, and
its doctests collect, in a venv without ROS. The decisions are :mod:`hrclab.ros.logic`'s.

* ``hrclab_camelot``: subscribes :data:`~hrclab.ros.logic.HUMAN_ACTION_TOPIC`, publishes one
  reply per human action on :data:`~hrclab.ros.logic.ROBOT_ACTION_TOPIC`.
* ``hrclab_room``: subscribes :data:`~hrclab.ros.logic.HUMAN_ACTION_TOPIC` (visits), publishes
  the robot's actions and plans (:data:`~hrclab.ros.logic.PLAN_TOPIC`) as the world makes them.

Both publish reliable, transient-local messages (a late subscriber gets the last
:data:`HISTORY` ones) and subscribe reliably. ROS parameters are declared from the settings'
fields (:class:`~hrclab.ros.logic.CamelotSettings`, :class:`~hrclab.ros.logic.RoomSettings`);
an optional one is declared unset. SIGINT / SIGTERM end the spin loop, the node is destroyed and
the context shut down; :func:`spin_node` returns the signal's number.
"""

from __future__ import annotations

import json
import signal
import threading
from collections.abc import Callable, Mapping
from typing import Any

from pydantic import BaseModel

from hrclab.ros.logic import (
    HUMAN_ACTION_TOPIC,
    PLAN_TOPIC,
    ROBOT_ACTION_TOPIC,
    BadMessage,
    CamelotSession,
    CamelotSettings,
    RoomSession,
    RoomSettings,
)

__all__ = ["HISTORY", "rclpy_missing", "run_camelot", "run_room", "spin_node"]

#: Messages a transient-local publisher keeps for late subscribers.
HISTORY = 100


def rclpy_missing() -> str | None:
    """None if ``import rclpy`` works here, else the reason (the CLI prints its own line).

    >>> isinstance(rclpy_missing(), (str, type(None)))
    True
    """
    try:
        import rclpy  # noqa: F401  # heavy optional import
        import std_msgs.msg  # noqa: F401  # heavy optional import
    except Exception as exc:  # ImportError, or a wheel whose middleware is missing
        return f"{type(exc).__name__}: {exc}"
    return None


def _qos(transient: bool):
    from rclpy.qos import (  # heavy optional import
        DurabilityPolicy,
        HistoryPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=HISTORY,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def _declare(node: Any, model: type[BaseModel], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Declare one ROS parameter per settings field (value: the override, else the default;
    an optional field without a value is declared unset) and return the values as set."""
    from rcl_interfaces.msg import ParameterDescriptor  # heavy optional import

    values: dict[str, Any] = {}
    for name, info in model.model_fields.items():
        value = overrides.get(name, info.default)
        if isinstance(value, int) and not isinstance(value, bool) and "StrictFloat" in str(info.annotation):
            value = float(value)  # a double parameter, also when given as 20
        desc = ParameterDescriptor(description=name, dynamic_typing=value is None)
        param = node.declare_parameter(name, value, desc)
        values[name] = param.value
    return values


def _publisher(node: Any, topic: str):
    from std_msgs.msg import String  # heavy optional import

    return node.create_publisher(String, topic, _qos(transient=True))


def _publish(pub: Any, payload: Mapping[str, Any]) -> None:
    from std_msgs.msg import String  # heavy optional import

    msg = String()
    msg.data = json.dumps(payload, allow_nan=False, separators=(",", ":"))
    pub.publish(msg)


def spin_node(node: Any, *, period: float = 0.05, on_tick: Callable[[], None] | None = None) -> int:
    """Spin ``node`` until SIGINT / SIGTERM (returned) or until the context is shut down (0).

    The signals are handled here, not by rclpy's own handler (``rclpy.init`` is called without
    it), so a stop always destroys the node and shuts the context down in order.
    """
    import rclpy  # heavy optional import
    from rclpy.executors import SingleThreadedExecutor  # heavy optional import

    stop = threading.Event()
    received: list[int] = []

    def handler(signum: int, frame: object) -> None:
        received.append(signum)
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=period)
            if on_tick is not None:
                try:
                    on_tick()
                except Exception as exc:  # a failed publish must not end the node
                    node.get_logger().error(f"{type(exc).__name__}: {exc}")
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)
    return received[0] if received else 0


def _handle(log: Any, handle: Callable[[str], Any], data: str) -> tuple[bool, Any]:
    """``(True, handle(data))``, or ``(False, None)`` once the message is logged as skipped: a bad
    message as a warning, any other error as an error, so that one message never ends the node."""
    try:
        return True, handle(data)
    except BadMessage as exc:
        log.warning(f"skipped message on {HUMAN_ACTION_TOPIC}: {exc}")
    except Exception as exc:  # never let one message end the node
        log.error(f"skipped message on {HUMAN_ACTION_TOPIC}: {type(exc).__name__}: {exc}")
    return False, None


def _init(args: list[str] | None):
    import rclpy  # heavy optional import
    from rclpy.signals import SignalHandlerOptions  # heavy optional import

    context = rclpy.Context()
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    return context


def _shutdown(node: Any, context: Any) -> None:
    node.destroy_node()
    if context.ok():
        context.shutdown()


def run_camelot(
    overrides: Mapping[str, Any], *, args: list[str] | None = None, name: str = "hrclab_camelot"
) -> int:
    """Run the Camelot node until a stop signal; returns the signal's number (0 otherwise).

    Bad settings raise ``ValueError`` before the node spins. Setting a parameter while the node
    runs is validated like a start-up value and takes effect at the next puzzle.
    """
    from rcl_interfaces.msg import SetParametersResult  # heavy optional import
    from rclpy.node import Node  # heavy optional import
    from std_msgs.msg import String  # heavy optional import

    session = CamelotSession(CamelotSettings(**dict(overrides)))  # refuse bad settings before ROS
    context = _init(args)
    node = Node(name, context=context)
    try:
        values = _declare(node, CamelotSettings, session.settings.model_dump())
        if values != session.settings.model_dump():  # --ros-args -p NAME:=VALUE won
            session = CamelotSession(CamelotSettings(**values))
        log = node.get_logger()
        pub = _publisher(node, ROBOT_ACTION_TOPIC)

        def on_params(params) -> Any:
            changes = {p.name: p.value for p in params if p.name in CamelotSettings.model_fields}
            try:
                what = session.update(**changes)
            except (ValueError, TypeError) as exc:
                log.warning(f"parameters refused: {str(exc).splitlines()[0]}")
                return SetParametersResult(successful=False, reason=str(exc).splitlines()[0])
            log.info(f"parameters {sorted(changes)}: {what}")
            return SetParametersResult(successful=True)

        node.add_on_set_parameters_callback(on_params)

        def on_message(msg: String) -> None:
            handled, reply = _handle(log, session.handle, msg.data)
            if not handled:
                return
            if reply is None:
                log.info(f"new puzzle ({session.puzzles}): {session.settings.model_dump()}")
                return
            _publish(pub, reply)

        node.create_subscription(String, HUMAN_ACTION_TOPIC, on_message, _qos(transient=False))
        log.info(f"ready: policy {session.policy.name}, {values}; listening on {HUMAN_ACTION_TOPIC}")
        return spin_node(node)
    finally:
        _shutdown(node, context)


def run_room(
    overrides: Mapping[str, Any], *, args: list[str] | None = None, name: str = "hrclab_room"
) -> int:
    """Run the room node until a stop signal; returns the signal's number (0 otherwise)."""
    from rclpy.node import Node  # heavy optional import
    from std_msgs.msg import String  # heavy optional import

    settings = RoomSettings(**dict(overrides))
    session = RoomSession(settings)  # bad settings raise before ROS starts
    context = _init(args)
    node = Node(name, context=context)
    try:
        values = _declare(node, RoomSettings, settings.model_dump())
        if values != settings.model_dump():  # --ros-args -p NAME:=VALUE won
            session = RoomSession(RoomSettings(**values))
        log = node.get_logger()
        pubs = {t: _publisher(node, t) for t in (ROBOT_ACTION_TOPIC, PLAN_TOPIC)}
        ended = [False]

        def on_message(msg: String) -> None:
            handled, visit = _handle(log, session.handle, msg.data)
            if not handled:
                return
            log.info(f"visit queued: {', '.join(m.label() for m in visit.moves)}")

        def tick() -> None:
            for topic, payload in session.outbox():
                _publish(pubs[topic], payload)
            for reason in session.rejections():
                log.warning(f"skipped visit (the room's rules refuse it): {reason}")
            if not ended[0] and session.started and not session.running:
                ended[0] = True
                if session.error is not None:
                    log.error(f"the room's world stopped: {type(session.error).__name__}: {session.error}")
                else:
                    log.info(
                        f"episode over at t = {session.world.now:.1f} s (complete: {session.world.done})"
                    )

        node.create_subscription(String, HUMAN_ACTION_TOPIC, on_message, _qos(transient=False))
        if not session.settings.wait_for_human:
            session.start()
        when = "the human's first visit" if session.settings.wait_for_human else "now"
        log.info(f"ready: {values}; listening on {HUMAN_ACTION_TOPIC}; the room's clock starts at {when}")
        return spin_node(node, on_tick=tick)
    finally:
        session.stop()
        _shutdown(node, context)
