"""
Test double of ``rclpy.impl.rcutils_logger``: the three logging filters of rclpy.

As in rclpy, each call site (file and line) keeps its own filter state, the throttle uses
system time by default, and a call site may not change severity or filter arguments.
"""

from __future__ import annotations

import sys
from typing import Any

import ros_double

from rclpy.clock import Clock


class RcutilsLogger:
    """Named logger recording what it emits in ``ros_double.graph().logs``."""

    def __init__(self, name: str = '') -> None:
        self.name = name
        self.contexts: dict[tuple[str, int], dict[str, Any]] = {}

    def log(self, message: str, severity: str, **kwargs: Any) -> bool:
        """Emit ``message`` unless a filter suppresses it; return whether it was emitted."""
        frame = sys._getframe(2)
        caller = (frame.f_code.co_filename, frame.f_lineno)
        allowed = {'throttle_duration_sec', 'throttle_time_source_type', 'skip_first', 'once'}
        unknown = set(kwargs) - allowed
        if unknown:
            msg = f'invalid logging filter parameters {sorted(unknown)}'
            raise TypeError(msg)
        context = self.contexts.get(caller)
        if context is None:
            context = {'severity': severity, 'kwargs': dict(kwargs), 'count': 0, 'last': None}
            self.contexts[caller] = context
        elif context['severity'] != severity:
            msg = 'Logger severity cannot be changed between calls.'
            raise ValueError(msg)
        elif context['kwargs'] != kwargs:
            msg = 'Logging filter parameters cannot be changed between calls.'
            raise ValueError(msg)
        context['count'] += 1
        if not self._should_log(context, kwargs):
            return False
        ros_double.graph().logs.append(ros_double.LogRecord(self.name, severity, message))
        return True

    @staticmethod
    def _should_log(context: dict[str, Any], kwargs: dict[str, Any]) -> bool:
        emit = True
        if 'throttle_duration_sec' in kwargs:
            clock = kwargs.get('throttle_time_source_type', Clock())
            now = clock.now().nanoseconds
            last = context['last']
            emit = last is None or now >= last + kwargs['throttle_duration_sec'] * 1e9
            if emit:
                context['last'] = now
        if kwargs.get('skip_first') and context['count'] == 1:
            emit = False
        if kwargs.get('once') and context['count'] > 1:
            emit = False
        return emit

    def debug(self, message: str, **kwargs: Any) -> bool:
        """Log at DEBUG severity."""
        return self.log(message, 'DEBUG', **kwargs)

    def info(self, message: str, **kwargs: Any) -> bool:
        """Log at INFO severity."""
        return self.log(message, 'INFO', **kwargs)

    def warning(self, message: str, **kwargs: Any) -> bool:
        """Log at WARN severity."""
        return self.log(message, 'WARN', **kwargs)

    def error(self, message: str, **kwargs: Any) -> bool:
        """Log at ERROR severity."""
        return self.log(message, 'ERROR', **kwargs)

    def fatal(self, message: str, **kwargs: Any) -> bool:
        """Log at FATAL severity."""
        return self.log(message, 'FATAL', **kwargs)
