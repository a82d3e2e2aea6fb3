"""
In-process stand-in for the ROS 2 graph behind the rclpy test double.

The fake ``rclpy`` package next to this module exposes only names that exist in rclpy
(Jazzy); everything a test needs to drive it (time, message injection, reading what was
published and logged) lives here, so the double's public surface stays the real one.

Semantics copied from Jazzy where the nodes depend on them:

* ``rclpy.init(args=[..., '--ros-args', '--params-file', F, '-p', 'n:=v'])`` parses the
  params file like rcl_yaml_param_parser: ``/**`` or node-name keys, ``ros__parameters``,
  nested maps joined with ``.``; YAML ints stay INTEGER (so ``1000`` fails against a
  DOUBLE parameter, as on a real system) and mixed int/float sequences are rejected.
* Messages are queued per subscription (keep-last ``depth``) and delivered by the
  executor, never synchronously inside ``publish``; a BEST_EFFORT publisher does not
  reach a RELIABLE subscription.
* System and steady time are one fake monotonic clock that only :func:`advance` moves;
  ROS time follows ``/clock`` when ``use_sim_time`` is true (rclpy ``TimeSource``).
* Graph queries (``count_publishers``, ``get_subscription_count`` …) count the fake graph's
  entities on the topic.

Not modelled, as a real Jazzy showed (rclpy 7.1.3, Cyclone DDS; its signatures equal the
table of ``test_rclpy_double_signatures.py``): discovery takes time (a node shows in the graph
before its readers have matched, and a volatile message published before is lost; here
everything matches at once); rclpy's signal handlers (here ``rclpy.init`` installs none); the
``/rosout`` publisher of a node's logger (logging through it after shutdown fails there); CPU
cost (≈ 200 µs per callback there, nothing here). tests/ros runs the nodes on the real one.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
import dataclasses
from pathlib import Path
import re
from typing import Any

import yaml

#: Nanoseconds of fake system/steady time at reset (non-zero, as a real clock is).
_START_NS = 1_000_000_000_000


@dataclasses.dataclass
class LogRecord:
    """One emitted log line: logger name, severity name, message."""

    logger: str
    severity: str
    message: str


@dataclasses.dataclass
class Graph:
    """Process-wide state of the fake ROS 2 graph."""

    now_ns: int = _START_NS
    initialized: bool = False
    overrides: dict[str, list[tuple[str, Any]]] = dataclasses.field(default_factory=dict)
    subscriptions: list[Any] = dataclasses.field(default_factory=list)
    publishers: list[Any] = dataclasses.field(default_factory=list)
    timers: list[Any] = dataclasses.field(default_factory=list)
    nodes: list[Any] = dataclasses.field(default_factory=list)
    logs: list[LogRecord] = dataclasses.field(default_factory=list)
    #: Every published message as (resolved topic, message), in order.
    sent: list[tuple[str, Any]] = dataclasses.field(default_factory=list)
    #: Exception ``rclpy.spin`` raises once the graph is idle (what ends ``main()``).
    spin_exit: type[BaseException] = KeyboardInterrupt
    #: Seconds of fake time ``rclpy.spin`` lets pass before raising ``spin_exit``.
    spin_duration: float = 0.0
    #: Wall time that passes per executed callback, so paced loops make progress.
    spin_step: float = 1e-3


_GRAPH = Graph()


def graph() -> Graph:
    """Return the current fake graph."""
    return _GRAPH


def reset() -> Graph:
    """Forget every node, message, override and log line; return the fresh graph."""
    global _GRAPH
    _GRAPH = Graph()
    return _GRAPH


def advance(seconds: float) -> None:
    """Move fake system/steady time forward by ``seconds``."""
    _GRAPH.now_ns += round(seconds * 1e9)


def published(topic: str) -> list[Any]:
    """Every message published on the resolved ``topic`` so far, oldest first."""
    return [msg for name, msg in _GRAPH.sent if name == topic]


def inject(topic: str, msg: Any) -> None:
    """Queue ``msg`` on ``topic`` as if an outside reliable publisher had sent it."""
    for sub in _GRAPH.subscriptions:
        if sub.topic_name == topic:
            sub._enqueue(msg)


def listen(*topics: str) -> None:
    """Add an outside reliable reader (a viewer, a recorder) on each resolved topic.

    The nodes publish a topic only while it has a matched reader; its messages are still the
    ones `published` lists.
    """
    from rclpy.qos import QoSProfile
    from rclpy.subscription import Subscription

    for topic in topics:
        _GRAPH.subscriptions.append(Subscription(object, topic, lambda msg: None,
                                                 QoSProfile(depth=10)))


def warnings(node_name: str | None = None) -> list[str]:
    """Messages logged at WARN or above, optionally only by ``node_name``'s logger."""
    return [
        r.message
        for r in _GRAPH.logs
        if r.severity in ('WARN', 'ERROR', 'FATAL') and node_name in (None, r.logger)
    ]


def spin_once() -> bool:
    """Run one ready callback (a queued message, else a due timer); return whether one ran."""
    for sub in list(_GRAPH.subscriptions):
        if sub._queue:
            sub.callback(sub._queue.popleft())
            return True
    due = [t for t in _GRAPH.timers if t.is_ready()]
    if due:
        timer = min(due, key=lambda t: t._next_call_ns)
        timer._fire()
        return True
    return False


def spin_until_idle(max_callbacks: int = 100_000) -> int:
    """Run callbacks until nothing is ready; return how many ran."""
    count = 0
    while count < max_callbacks and spin_once():
        count += 1
    return count


def spin_until(done: Callable[[], bool], step: float = 1e-3, max_callbacks: int = 100_000) -> int:
    """Run callbacks (advancing fake time by ``step`` when idle) until ``done()``; return count.

    A lockstep loop (plant, observer, controller answering each other) is never idle, so it
    is run until a condition, not for a fake wall time.
    """
    count = 0
    while not done():
        if count >= max_callbacks:
            msg = f'condition not reached after {max_callbacks} callbacks'
            raise RuntimeError(msg)
        if spin_once():
            count += 1
        else:
            advance(step)
    return count


def run_for(seconds: float, step: float = 1e-3) -> None:
    """Alternate advancing fake time by ``step`` and running every ready callback."""
    end = _GRAPH.now_ns + round(seconds * 1e9)
    while _GRAPH.now_ns < end:
        advance(step)
        spin_until_idle()


def parse_ros_args(args: list[str] | None) -> dict[str, list[tuple[str, Any]]]:
    """Collect parameter overrides from ``--ros-args`` (``--params-file``, ``-p``) per node key."""
    overrides: dict[str, list[tuple[str, Any]]] = {}
    if not args or '--ros-args' not in args:
        return overrides
    rest = args[args.index('--ros-args') + 1 :]
    i = 0
    while i < len(rest):
        flag = rest[i]
        if flag == '--':
            break
        if flag == '--params-file':
            for key, values in _read_params_file(Path(rest[i + 1])).items():
                overrides.setdefault(key, []).extend(values)
            i += 2
        elif flag in ('-p', '--param'):
            name, _, text = rest[i + 1].partition(':=')
            overrides.setdefault('/**', []).append((name, _yaml_value(name, text)))
            i += 2
        elif flag in ('-r', '--remap', '--log-level'):
            i += 2
        else:
            i += 1
    return overrides


def _read_params_file(path: Path) -> dict[str, list[tuple[str, Any]]]:
    data = yaml.safe_load(path.read_text(encoding='utf-8')) or {}
    result: dict[str, list[tuple[str, Any]]] = {}
    for node_key, body in data.items():
        params = (body or {}).get('ros__parameters')
        if params is None:
            msg = f'{path}: node key {node_key!r} has no ros__parameters map'
            raise ValueError(msg)
        result[str(node_key)] = list(_flatten('', params))
    return result


def _flatten(prefix: str, tree: dict[str, Any]) -> Any:
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            yield from _flatten(name, value)
        else:
            yield name, _checked_value(name, value)


def _yaml_value(name: str, text: str) -> Any:
    return _checked_value(name, yaml.safe_load(text))


# rcl types a plain scalar itself: '1e-3' is a double there, a string for PyYAML (YAML 1.1).
_FLOAT_TEXT = re.compile(r'^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$')


def _rcl_scalar(value: Any) -> Any:
    if isinstance(value, str) and _FLOAT_TEXT.match(value):
        return float(value)
    return value


def _checked_value(name: str, value: Any) -> Any:
    value = [_rcl_scalar(v) for v in value] if isinstance(value, list) else _rcl_scalar(value)
    # rcl_yaml_param_parser refuses sequences whose items have different types.
    if isinstance(value, list) and len({type(v) for v in value}) > 1:
        msg = f'parameter {name!r}: sequence should be of same type, got {value!r}'
        raise ValueError(msg)
    return value


def node_overrides(node_name: str, namespace: str) -> dict[str, Any]:
    """Overrides that apply to one node: ``/**`` first, then its own keys (later wins)."""
    ns = namespace.rstrip('/')
    keys = ('/**', node_name, f'/{node_name}', f'{ns}/{node_name}', f'/**/{node_name}')
    merged: dict[str, Any] = {}
    for key in dict.fromkeys(keys):
        merged.update(dict(_GRAPH.overrides.get(key, [])))
    return merged


def resolve(topic: str, node_name: str, namespace: str) -> str:
    """Resolve a relative, private or absolute topic name as rcl does (no remapping)."""
    ns = namespace if namespace.startswith('/') else '/' + namespace
    if topic.startswith('/'):
        return topic
    if topic.startswith('~'):
        base = f'{ns.rstrip("/")}/{node_name}'
        return base + topic[1:]
    return f'{ns.rstrip("/")}/{topic}'


def new_queue(depth: int) -> deque[Any]:
    """Keep-last queue of ``depth`` messages."""
    return deque(maxlen=max(depth, 1))
