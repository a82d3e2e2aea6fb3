"""Several observer settings evaluated on one recorded run, in parallel processes.

Each ``--sweep NAME=V1,V2,...`` gives one parameter's values, several combine as a Cartesian
product; each setting (``-p`` overrides on the evaluation's) runs `evaluation.evaluate` in a
worker of a `concurrent.futures.ProcessPoolExecutor`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import itertools
from typing import Any

from flexbeam_msgs_py.errors import ParameterError
from flexbeam_observer.evaluation import evaluate, text_table
from flexbeam_observer.metrics import ErrorMetrics
from flexbeam_observer.series import RunSeries

DEFAULT_WORKERS = 2
"""Worker processes (the target machines have two cores)."""

BuildParameters = Callable[[Sequence[str]], Mapping[str, Any]]
"""Turns a setting's ``NAME:=VALUE`` overrides into validated parameters (picklable)."""


@dataclass(frozen=True)
class SweepRow:
    """The evaluation of one setting: its ``NAME:=VALUE`` overrides and metrics."""

    setting: tuple[str, ...]
    metrics: tuple[ErrorMetrics, ...]

    def as_dict(self) -> dict[str, Any]:
        """Return the row as a JSON-ready dict."""
        return {
            'setting': list(self.setting),
            'metrics': {m.name: m.as_dict() for m in self.metrics},
        }


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas outside brackets: ``'[1, 2],[3, 4]'`` → two values."""
    values, depth, start = [], 0, 0
    for i, char in enumerate(text):
        if char in '[{':
            depth += 1
        elif char in ']}':
            depth -= 1
        elif char == ',' and depth == 0:
            values.append(text[start:i].strip())
            start = i + 1
    values.append(text[start:].strip())
    return values


def parse_sweep(options: Sequence[str]) -> list[tuple[str, ...]]:
    """Expand ``NAME=V1,V2,...`` options into settings (``NAME:=VALUE`` lists); ParameterError."""
    if not options:
        return []
    axes = []
    for option in options:
        name, sep, rest = option.partition('=')
        values = split_values(rest) if sep else []
        if not sep or not name.strip() or not values or any(v == '' for v in values):
            msg = (
                f'--sweep {option!r}: expected NAME=V1,V2,... e.g. observer.kp=[22,17,8],[44,34,8]'
            )
            raise ParameterError(msg)
        axes.append([f'{name.strip()}:={value}' for value in values])
    return [tuple(combo) for combo in itertools.product(*axes)]


def _evaluate_setting(
    series: RunSeries, build: BuildParameters, setting: tuple[str, ...]
) -> SweepRow:
    return SweepRow(setting, evaluate(series, build(setting)).metrics)


def run_sweep(
    series: RunSeries,
    build: BuildParameters,
    settings: Sequence[tuple[str, ...]],
    workers: int = DEFAULT_WORKERS,
) -> list[SweepRow]:
    """Evaluate each setting, ``workers`` processes at a time, all built by ``build`` first."""
    for setting in settings:
        build(setting)
    if workers <= 1:
        return [_evaluate_setting(series, build, s) for s in settings]
    # Imported here: the process pool's import slows every `flexbeam eval` start-up.
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_evaluate_setting, series, build, s) for s in settings]
        return [future.result() for future in futures]


def format_sweep(rows: Sequence[SweepRow]) -> str:
    """One line per setting: RMS and time to 1 % of each quantity."""
    if not rows:
        return ''
    # Short names (θ̃, not θ̃ = θ̂ − θ) keep the row of one setting on a terminal line.
    names = [m.name.split(' = ')[0] for m in rows[0].metrics]
    header = ['setting'] + [f'{n} {col}' for n in names for col in ('RMS', 't1%')]
    table = [header]
    for row in rows:
        cells = [' '.join(row.setting)]
        for m in row.metrics:
            cells += [f'{m.rms:.2e}', 'never' if m.t_1pct is None else f'{m.t_1pct:.2f}']
        table.append(cells)
    return '\n'.join(text_table(table))
