"""Test double of ``rclpy`` (Jazzy): the top-level functions the flexbeam nodes call."""

from __future__ import annotations

from typing import Any

import ros_double


def init(
    *,
    args: list[str] | None = None,
    context: Any = None,
    domain_id: int | None = None,
    signal_handler_options: Any = None,
) -> None:
    """Initialise the fake context and read parameter overrides from ``--ros-args``."""
    graph = ros_double.graph()
    if graph.initialized:
        msg = 'Context.init() must only be called once'
        raise RuntimeError(msg)
    graph.overrides = ros_double.parse_ros_args(args)
    graph.initialized = True


def ok(*, context: Any = None) -> bool:
    """Whether the fake context is initialised and not shut down."""
    return ros_double.graph().initialized


def shutdown(*, context: Any = None, uninstall_handlers: bool | None = None) -> None:
    """Shut the context down; raise if it was not initialised, as rclpy does."""
    graph = ros_double.graph()
    if not graph.initialized:
        msg = 'Context must be initialized before it can be shutdown'
        raise RuntimeError(msg)
    graph.initialized = False


def try_shutdown(*, context: Any = None) -> None:
    """Shut the context down if it is still up."""
    ros_double.graph().initialized = False


def spin(node: Any, executor: Any = None) -> None:
    """
    Run callbacks, then raise ``graph().spin_exit`` (KeyboardInterrupt by default).

    Fake time advances by ``spin_step`` per executed callback or idle round until
    ``spin_duration`` has passed, so paced timers fire as they would in real time.
    """
    graph = ros_double.graph()
    end = graph.now_ns + round(graph.spin_duration * 1e9)
    while graph.initialized and graph.now_ns < end:
        ros_double.advance(graph.spin_step)
        ros_double.spin_until_idle()
    raise graph.spin_exit


def spin_once(node: Any, *, executor: Any = None, timeout_sec: float | None = None) -> None:
    """Run at most one ready callback."""
    ros_double.spin_once()
