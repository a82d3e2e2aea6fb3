"""Run summary of the embedded closed loop: the numbers `flexbeam sil` prints at the end.

The tracker keeps only running values (memory does not grow with the run) and watches the tip
deflection's envelope for sustained growth (`flexbeam_controller.growth`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
import json
import math

import numpy as np
import numpy.typing as npt

from flexbeam_controller.growth import TIP_FLOOR_M, GrowthDetector, GrowthEvent

FloatArray = npt.NDArray[np.float64]

#: Time at which the paper claims the observer has converged ("within 4 s") [s].
OBSERVER_CHECK_TIME_S = 4.0
#: Tip deflection threshold of the settling time [m] (issue 4: "stays below 1 mm").
TIP_SETTLE_THRESHOLD_M = 1e-3


@dataclass(frozen=True)
class RunSummary:
    """Figures of one closed-loop run (the names carry the units; `SummaryTracker.finish`).

    ``tip_settle_time_s``: from when |u(t, l)| stays below 1 mm (0: never above; the end time if
    still above); ``growth_*``: sustained growth of |u(t, l)| (`flexbeam_controller.growth`), None
    if none; the fault counts are 0 without ``faults.*``.
    """

    final_error_rad: float
    max_tip_deflection_m: float
    final_tip_deflection_m: float
    observer_error_rad_4s: float | None
    observer_error_rad_final: float
    saturation_count: int
    real_time_factor: float
    interrupted: bool
    simulated_time_s: float
    steps: int
    tip_settle_time_s: float
    max_root_shear_n: float
    dropped_samples: int
    actuator_saturation_count: int
    growth_onset_s: float | None = None
    growth_detected_s: float | None = None
    growth_rate_per_s: float | None = None
    stopped_on_growth: bool = False

    def to_json(self) -> str:
        """Return the summary as a JSON object (keys as the attribute names)."""
        return json.dumps(asdict(self), indent=2, sort_keys=True) + '\n'

    def table(self) -> str:
        """Return the summary as an aligned plain-text table."""

        def fmt(value: float | None, unit: str) -> str:
            return 'n/a (run shorter than 4 s)' if value is None else f'{value:.4g} {unit}'

        rows = [
            ('simulated time', f'{self.simulated_time_s:.4g} s ({self.steps} steps)'),
            ('final |e| = |θ − θd|', fmt(self.final_error_rad, 'rad')),
            ('max |u(t,l)|', fmt(self.max_tip_deflection_m, 'm')),
            ('final |u(t,l)|', fmt(self.final_tip_deflection_m, 'm')),
            ('observer |θ̂ − θ| at 4 s', fmt(self.observer_error_rad_4s, 'rad')),
            ('observer |θ̂ − θ| at end', fmt(self.observer_error_rad_final, 'rad')),
            ('|u(t,l)| < 1 mm from', fmt(self.tip_settle_time_s, 's')),
            ('max |EI u‴(t,0)|', fmt(self.max_root_shear_n, 'N')),
            ('torque saturations', f'{self.saturation_count} periods'),
            ('sustained growth', self._growth_text()),
            ('real-time factor', f'{self.real_time_factor:.3g}'),
            ('interrupted', 'yes' if self.interrupted else 'no'),
        ]
        if self.dropped_samples or self.actuator_saturation_count:
            rows.insert(-2, ('dropped JointStates', f'{self.dropped_samples}'))
            rows.insert(-2, ('actuator saturations', f'{self.actuator_saturation_count}'))
        width = max(len(name) for name, _ in rows)
        return '\n'.join(f'{name:<{width}}  {value}' for name, value in rows) + '\n'

    def _growth_text(self) -> str:
        if self.growth_onset_s is None or self.growth_rate_per_s is None:
            return 'none'
        stopped = ', run stopped there' if self.stopped_on_growth else ''
        ratio = math.exp(self.growth_rate_per_s)
        return (f'of |u(t,l)| from {self.growth_onset_s:.4g} s (×{ratio:.3g} per second, '
                f'detected at {self.growth_detected_s:.4g} s{stopped})')


class SummaryTracker:
    """Running figures of a run towards θd [rad]; ``on_growth`` gets the `GrowthEvent` once."""

    def __init__(self, theta_d: FloatArray,
                 on_growth: Callable[[GrowthEvent], None] | None = None) -> None:
        self._theta_d = np.asarray(theta_d, dtype=np.float64)
        # 1 s windows of |u(t, l)|, counted from 1 mm (what a node watching |û(t, l)| uses).
        self._growth = GrowthDetector(TIP_FLOOR_M)
        self._on_growth = on_growth
        self._max_tip = 0.0
        self._last_tip = math.nan
        self._last_error = math.nan
        self._last_observer_error = math.nan
        self._observer_error_4s: float | None = None
        self._t = 0.0
        self._steps = 0
        self._last_above = -math.inf
        self._max_shear = 0.0
        self._period = math.nan

    def observe(self, t: float, theta: FloatArray, theta_hat: FloatArray | None, tip: float,
                root_shear: float) -> None:
        """Record t [s], θ, θ̂ [rad] (None before an estimate), u(t, l) [m], EI u'''(t, 0) [N]."""
        if self._steps > 0 and math.isnan(self._period):
            self._period = t - self._t
        self._t = t
        self._last_tip = abs(tip)
        self._report(self._growth.update(t, self._last_tip))
        self._max_tip = max(self._max_tip, self._last_tip)
        if self._last_tip >= TIP_SETTLE_THRESHOLD_M:
            self._last_above = t
        self._max_shear = max(self._max_shear, abs(root_shear))
        # sqrt(d.dot(d)) is what numpy.linalg.norm computes for a vector, without its overhead.
        error = theta - self._theta_d
        self._last_error = math.sqrt(float(error.dot(error)))
        if theta_hat is None:
            return
        error = theta_hat - theta
        self._last_observer_error = math.sqrt(float(error.dot(error)))
        # The first sample at or after 4 s (the sampling grid hits 4 s up to round-off).
        if self._observer_error_4s is None and t >= OBSERVER_CHECK_TIME_S - 1e-9:
            self._observer_error_4s = self._last_observer_error

    def observe_many(self, t: FloatArray, theta: FloatArray, theta_hat: FloatArray,
                     tip: FloatArray, root_shear: FloatArray, stepped: bool = False) -> None:
        """Record K instants, as K calls of `observe` (``stepped``: `count_step` before each)."""
        count = len(t)
        if count == 0:
            return
        for k in range(count):
            # The period is the first gap between two samples with a step between them.
            if not math.isnan(self._period):
                break
            if self._steps + (k + 1 if stepped else 0) > 0:
                self._period = float(t[k]) - (self._t if k == 0 else float(t[k - 1]))
        if stepped:
            self._steps += count
        self._t = float(t[-1])
        tips = np.abs(tip)
        self._last_tip = float(tips[-1])
        self._report(self._growth.update_many(t, tips))
        # max() of observe skips NaN (a NaN never compares greater): fmax does the same.
        self._max_tip = float(np.fmax.reduce(tips, initial=self._max_tip))
        above = np.flatnonzero(tips >= TIP_SETTLE_THRESHOLD_M)
        if above.size:
            self._last_above = float(t[above[-1]])
        self._max_shear = float(np.fmax.reduce(np.abs(root_shear), initial=self._max_shear))
        error = theta[-1] - self._theta_d
        self._last_error = math.sqrt(float(error.dot(error)))
        error = theta_hat[-1] - theta[-1]
        self._last_observer_error = math.sqrt(float(error.dot(error)))
        if self._observer_error_4s is None:
            late = np.flatnonzero(t >= OBSERVER_CHECK_TIME_S - 1e-9)
            if late.size:
                error = theta_hat[late[0]] - theta[late[0]]
                self._observer_error_4s = math.sqrt(float(error.dot(error)))

    @property
    def growth(self) -> GrowthEvent | None:
        """The sustained growth detected so far (None until it is)."""
        return self._growth.event

    def _report(self, event: GrowthEvent | None) -> None:
        if event is not None and self._on_growth is not None:
            self._on_growth(event)

    def count_step(self) -> None:
        """Count one simulated control period."""
        self._steps += 1

    def finish(self, saturation_count: int, wall_time_s: float, interrupted: bool,
               dropped_samples: int = 0, actuator_saturation_count: int = 0,
               stopped_on_growth: bool = False) -> RunSummary:
        """Return the summary of the run so far, with the loop's counts and wall time [s]."""
        if self._last_above == -math.inf:
            settle = 0.0
        elif self._last_above >= self._t or math.isnan(self._period):
            settle = self._t
        else:
            # Still above at the last sample ≥ 1 mm; below from the next sample on.
            settle = self._last_above + self._period
        rtf = self._t / max(wall_time_s, 1e-9)
        growth = self._growth.event
        return RunSummary(
            final_error_rad=self._last_error,
            max_tip_deflection_m=self._max_tip,
            final_tip_deflection_m=self._last_tip,
            observer_error_rad_4s=self._observer_error_4s,
            observer_error_rad_final=self._last_observer_error,
            saturation_count=int(saturation_count),
            real_time_factor=rtf,
            interrupted=bool(interrupted),
            simulated_time_s=self._t,
            steps=self._steps,
            tip_settle_time_s=settle,
            max_root_shear_n=self._max_shear,
            dropped_samples=int(dropped_samples),
            actuator_saturation_count=int(actuator_saturation_count),
            growth_onset_s=None if growth is None else growth.onset_s,
            growth_detected_s=None if growth is None else growth.detected_s,
            growth_rate_per_s=None if growth is None else growth.rate_per_s,
            stopped_on_growth=bool(stopped_on_growth),
        )
