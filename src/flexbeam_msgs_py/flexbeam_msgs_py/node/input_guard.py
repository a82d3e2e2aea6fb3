"""Validation of every sample that enters a flexbeam core: the one gate for bad input.

Wherever a message enters (observer, controller, plant, ``flexbeam eval``) it passes an
`InputGuard`, which never raises on data: it drops a sample (`DROP_REASONS`) or uses it with the
verdict ``RESTART`` after a gap or a clock reset (`RESTART_REASONS`, the observer then
re-initialises instead of integrating eqs. 23-25 across the gap), counts each event per reason
and warns at most once per reason every ``warn_interval`` seconds. The table of reasons and
conditions is docs/robustness.md, "Bad input everywhere a message enters".
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
import enum
import logging
import math
import time
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexbeam_msgs_py.errors import MessageError

T = TypeVar('T')

#: Reasons for which a sample is dropped.
DROP_REASONS = ('malformed', 'non_finite', 'wrong_length', 'out_of_range', 'missing_joint',
                'duplicate_joint', 'bad_stamp', 'time_repeated', 'time_backwards')

#: Bounds: |θ| ≤ 1000 rad (160 turns), |θ̇| ≤ 1000 rad/s, |τ| ≤ 1e5 N m.
PHYSICAL_LIMITS: Mapping[str, float] = {'position': 1e3, 'velocity': 1e3, 'effort': 1e5}
#: Reasons for which a sample is used but the consumer restarts from it.
RESTART_REASONS = ('gap', 'clock_reset')

# What converting a hostile message can raise: contract violations (MessageError), and what
# numpy and attribute access raise on fields of the wrong type or shape.
_CONVERSION_ERRORS = (MessageError, ValueError, TypeError, IndexError, AttributeError,
                      OverflowError)


class Verdict(enum.Enum):
    """What the consumer does with a sample: use, ignore, or use re-initialising (RESTART)."""

    ACCEPT = 'accept'
    DROP = 'drop'
    RESTART = 'restart'


@dataclass(frozen=True)
class Admission:
    """The guard's decision on one sample: a `Verdict` and its reason (None: plain accept)."""

    verdict: Verdict
    reason: str | None = None

    @property
    def usable(self) -> bool:
        """True when the sample may be used (ACCEPT or RESTART)."""
        return self.verdict is not Verdict.DROP


_ACCEPT = Admission(Verdict.ACCEPT)
_REASONS = DROP_REASONS + RESTART_REASONS
_ACCEPT_CODE, _DROP_CODE, _RESTART_CODE = 0, 1, 2
_VERDICTS = (Verdict.ACCEPT, Verdict.DROP, Verdict.RESTART)


@dataclass(frozen=True, eq=False)
class Admissions:
    """Decisions on K samples: ``codes`` 0 ACCEPT, 1 DROP, 2 RESTART; ``reasons`` (−1: none)."""

    codes: NDArray[np.int8]
    reasons: NDArray[np.int8]

    def __len__(self) -> int:
        return int(self.codes.size)

    def __getitem__(self, k: int) -> Admission:
        """Sample k's decision as `InputGuard.admit` returns it."""
        reason = int(self.reasons[k])
        return Admission(_VERDICTS[self.codes[k]], None if reason < 0 else _REASONS[reason])

    @property
    def usable(self) -> NDArray[np.bool_]:
        """Mask of the samples to use (ACCEPT or RESTART)."""
        usable: NDArray[np.bool_] = self.codes != _DROP_CODE
        return usable

    @property
    def restarts(self) -> NDArray[np.bool_]:
        """Mask of the samples with the verdict RESTART."""
        restarts: NDArray[np.bool_] = self.codes == _RESTART_CODE
        return restarts


class InputGuard:
    """Validates the samples of one input stream; counts and reports what it rejects.

    ``source`` names the stream in warnings; ``lengths`` the length of each array of a sample, the
    arrays in ``optional`` may be empty (θ̇ when only θ is measured). ``period`` [s] (1/sim.rate_hz)
    is the unit of ``gap_periods``: a sample further after (before) the last one is a gap (clock
    reset) and gets RESTART. Warnings of one reason come at most every ``warn_interval`` [s] of
    ``clock``, through ``warn`` (default the ``flexbeam.input`` logger).
    """

    def __init__(
        self,
        source: str,
        lengths: Mapping[str, int],
        period: float,
        *,
        optional: frozenset[str] = frozenset(),
        gap_periods: int = 20,
        warn_interval: float = 1.0,
        warn: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._source = source
        self._lengths = dict(lengths)
        self._optional = optional
        # Half a period of slack: stamps are rounded to nanoseconds.
        self._gap = (gap_periods + 0.5) * period
        self._warn_interval = warn_interval
        self._warn = warn if warn is not None else logging.getLogger('flexbeam.input').warning
        self._clock = clock
        self._last_t: float | None = None
        self._counts = dict.fromkeys(DROP_REASONS + RESTART_REASONS, 0)
        self._last_warning: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self.accepted = 0
        """Number of usable samples (ACCEPT or RESTART)."""

    @property
    def counts(self) -> dict[str, int]:
        """Events so far per reason (a copy)."""
        return dict(self._counts)

    @property
    def dropped(self) -> int:
        """Number of samples dropped so far."""
        return sum(self._counts[reason] for reason in DROP_REASONS)

    @property
    def last_time(self) -> float | None:
        """Stamp of the last usable sample [s], None before the first."""
        return self._last_t

    def convert(self, decode: Callable[[], T]) -> T | None:
        """Run the conversion ``decode()``; a conversion error becomes a counted drop (None)."""
        try:
            return decode()
        except _CONVERSION_ERRORS as err:
            self.reject(_classify(err), f'{type(err).__name__}: {err}')
            return None

    def admit(
        self,
        t: float | None,
        *,
        names: object = None,
        joints: tuple[str, ...] = (),
        **arrays: object,
    ) -> Admission:
        """Check one sample and decide what to do with it.

        ``t``: its stamp [s], None for a message without one (no time checks); ``names``, when
        given, must hold the ``joints`` the consumer needs; ``arrays`` by name, of the ``lengths``.
        """
        problem = self._array_problem(arrays) or _name_problem(names, joints)
        if problem is not None:
            return self.reject(*problem)
        if t is None:
            self.accepted += 1
            return _ACCEPT
        return self._admit_time(t)

    def admit_many(
        self,
        t: ArrayLike | None,
        *,
        names: object = None,
        joints: tuple[str, ...] = (),
        **arrays: ArrayLike,
    ) -> Admissions:
        """Check K samples at once: the same as `admit` called on each sample in order.

        ``t``: (K,) stamps [s] or None; ``arrays``: (K, L) blocks (L = 0: empty); ``names`` shared.
        ValueError if ``t`` or an array does not have one entry (row) per sample.
        """
        stamps = None if t is None else np.asarray(t, dtype=np.float64).reshape(-1)
        blocks = {key: np.asarray(value, dtype=np.float64) for key, value in arrays.items()}
        sizes = {block.shape[0] for block in blocks.values() if block.ndim == 2}
        if stamps is not None:
            sizes.add(stamps.size)
        if len(sizes) != 1 or any(block.ndim != 2 for block in blocks.values()):
            msg = f'admit_many needs (K,) stamps and (K, L) arrays, got {len(sizes)} sizes'
            raise ValueError(msg)
        count = sizes.pop()
        # First problem of each sample in the order `admit` checks: the arrays in keyword
        # order (shape, finiteness, range), then the names; -1 = none.
        problem = np.full(count, -1, dtype=np.int64)
        culprit = np.full(count, -1, dtype=np.int64)
        for index, (key, block) in enumerate(blocks.items()):
            for reason, bad in self._block_problems(key, block):
                first = (problem < 0) & bad
                problem[first], culprit[first] = _REASONS.index(reason), index
        name_problem = _name_problem(names, joints)
        if name_problem is not None:
            problem[problem < 0] = _REASONS.index(name_problem[0])
        events: list[tuple[int, str, str]] = []
        keys = list(blocks)
        for k in np.flatnonzero(problem >= 0).tolist():
            reason = _REASONS[problem[k]]
            if culprit[k] < 0:
                assert name_problem is not None
                events.append((k, reason, name_problem[1]))
            else:
                key = keys[culprit[k]]
                events.append((k, reason, self._row_detail(reason, key, blocks[key][k])))
        valid = np.flatnonzero(problem < 0)
        if stamps is None:
            self.accepted += valid.size
        else:
            events += self._time_events(stamps[valid], valid)
        events.sort(key=lambda event: event[0])
        codes = np.zeros(count, dtype=np.int8)
        reasons = np.full(count, -1, dtype=np.int8)
        for k, reason, detail in events:
            restart = reason in RESTART_REASONS
            codes[k] = _RESTART_CODE if restart else _DROP_CODE
            reasons[k] = _REASONS.index(reason)
            self._record(reason, detail)
        return Admissions(codes, reasons)

    def _block_problems(
        self, key: str, block: NDArray[np.float64]
    ) -> list[tuple[str, NDArray[np.bool_]]]:
        # The checks of `_array_problem` on every row at once, in its order.
        count, width = block.shape
        if width != self._lengths[key] and not (key in self._optional and width == 0):
            return [('wrong_length', np.ones(count, dtype=bool))]
        # Reduced down the columns of a Fortran-ordered copy: faster than per row, same results.
        block = np.asfortranarray(block)
        finite: NDArray[np.bool_] = np.logical_and.reduce(np.isfinite(block), axis=1)
        if not width:
            return [('non_finite', ~finite)]
        magnitude = np.where(finite[:, None], np.abs(block), 0.0).max(axis=1)
        beyond: NDArray[np.bool_] = finite & (magnitude > PHYSICAL_LIMITS.get(key, math.inf))
        return [('non_finite', ~finite), ('out_of_range', beyond)]

    def _row_detail(self, reason: str, key: str, row: NDArray[np.float64]) -> str:
        # The warning text of a sample's array (a row of `admit_many`'s block).
        if reason == 'wrong_length':
            return f'{key} has shape {row.shape}, expected ({self._lengths[key]},)'
        if reason == 'non_finite':
            return f'{key} = {row.tolist()} is not finite'
        bound = PHYSICAL_LIMITS.get(key, math.inf)
        return f'{key} = {row.tolist()} beyond ±{bound:g}'

    def _time_events(
        self, times: NDArray[np.float64], samples: NDArray[np.intp]
    ) -> list[tuple[int, str, str]]:
        # `_time_rule` on ``times`` in order, except where the verdict is known: a finite stamp
        # at most the gap after a usable sample is a plain accept.
        events: list[tuple[int, str, str]] = []
        with np.errstate(invalid='ignore'):  # inf − inf: not plain, the rule says why
            steps = np.diff(times)
            plain = np.isfinite(times[1:]) & (steps > 0.0) & (steps <= self._gap)
        # The samples that are not plain accepts even after a usable one.
        others = np.flatnonzero(~plain) + 1
        i, size = 0, times.size
        while i < size:
            rule = self._time_rule(float(times[i]))
            usable = rule is None or rule[0] in RESTART_REASONS
            if rule is not None:
                events.append((int(samples[i]), *rule))
            i += 1
            if usable:
                self.accepted += 1
                position = int(np.searchsorted(others, i))
                j = int(others[position]) if position < others.size else size
                if j > i:
                    self.accepted += j - i
                    self._last_t = float(times[j - 1])
                    i = j
        return events

    def reject(self, reason: str, detail: str) -> Admission:
        """Count a dropped sample and warn (rate-limited); return the DROP admission."""
        self._record(reason, detail)
        return Admission(Verdict.DROP, reason)

    def _admit_time(self, t: object) -> Admission:
        try:
            stamp = float(t)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return self.reject('bad_stamp', f'stamp {t!r} is not a number')
        rule = self._time_rule(stamp)
        if rule is None:
            self.accepted += 1
            return _ACCEPT
        reason, detail = rule
        self._record(reason, detail)
        if reason in RESTART_REASONS:
            self.accepted += 1
            return Admission(Verdict.RESTART, reason)
        return Admission(Verdict.DROP, reason)

    def _time_rule(self, stamp: float) -> tuple[str, str] | None:
        # The time rules: None for a plain accept, else the reason and the warning text. A
        # usable stamp (accept or restart) becomes the last one; nothing is counted here.
        if not math.isfinite(stamp):
            return 'bad_stamp', f'stamp {stamp} is not finite'
        last = self._last_t
        rule = None
        if last is not None:
            step = stamp - last
            if step == 0.0:
                return 'time_repeated', f'stamp {stamp:.9f} s repeated'
            if -step > self._gap:
                rule = 'clock_reset', f'time jumped back from {last:.6f} s to {stamp:.6f} s'
            elif step < 0.0:
                return 'time_backwards', f'stamp {stamp:.9f} s older than last {last:.9f} s'
            elif step > self._gap:
                rule = 'gap', f'{step:.6f} s without a sample (from {last:.6f} s)'
        self._last_t = stamp
        return rule

    def _array_problem(self, arrays: Mapping[str, object]) -> tuple[str, str] | None:
        for key, value in arrays.items():
            try:
                array: NDArray[np.float64] = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError, OverflowError) as err:
                return 'malformed', f'{key}: {type(err).__name__}: {err}'
            empty_ok = key in self._optional and array.size == 0
            if array.ndim != 1 or (array.shape[0] != self._lengths[key] and not empty_ok):
                reason = 'wrong_length'
            elif not np.all(np.isfinite(array)):
                reason = 'non_finite'
            elif array.size and np.max(np.abs(array)) > PHYSICAL_LIMITS.get(key, math.inf):
                reason = 'out_of_range'
            else:
                continue
            return reason, self._row_detail(reason, key, array)
        return None

    def _record(self, reason: str, detail: str) -> None:
        self._counts[reason] += 1
        now = self._clock()
        last = self._last_warning.get(reason)
        if last is not None and now - last < self._warn_interval:
            self._suppressed[reason] = self._suppressed.get(reason, 0) + 1
            return
        self._last_warning[reason] = now
        suppressed = self._suppressed.pop(reason, 0)
        verb = 'restarting from' if reason in RESTART_REASONS else 'dropped'
        more = f' ({suppressed} similar suppressed)' if suppressed else ''
        self._warn(
            f'{self._source}: {verb} sample: {reason}: {detail}; '
            f'{self._counts[reason]} so far{more}'
        )


def _name_problem(names: object, joints: tuple[str, ...]) -> tuple[str, str] | None:
    if names is None:
        return None
    try:
        listed = [str(name) for name in names]  # type: ignore[attr-defined]
    except TypeError as err:
        return 'malformed', f'name: {err}'
    seen: set[str] = set()
    for name in listed:
        if name in seen:
            return 'duplicate_joint', f'joint {name!r} appears twice in {listed}'
        seen.add(name)
    missing = [joint for joint in joints if joint not in seen]
    if missing:
        return 'missing_joint', f'joints {missing} missing from {listed}'
    return None


def _classify(err: Exception) -> str:
    """Map a conversion error to a reason (MessageError text names the rule it broke)."""
    if not isinstance(err, MessageError):
        return 'malformed'
    text = str(err).lower()
    for reason, words in (
        ('duplicate_joint', ('duplicate', 'twice', 'distinct')),
        ('missing_joint', ('missing', 'lacks')),
        ('non_finite', ('finite', 'nan')),
        ('wrong_length', ('length', 'shape', 'values', 'positions')),
        ('bad_stamp', ('stamp',)),
    ):
        if any(word in text for word in words):
            return reason
    return 'malformed'
