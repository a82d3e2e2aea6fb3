"""Long runs of the embedded loop: why the default scenario diverges after ≈ 24 s (issue 14).

Runs the paper scenario for ``--duration`` seconds (default 30) through `flexbeam sil`'s
`ClosedLoop` for each variant below and prints a Markdown table (docs/controller.md, "Long runs"):

* final ‖θ − θd‖, max and final |u(t, l)|, saturated periods and when the first came (to
  the 0.5 s sampling of E_p, or the runner's 1000-period blocks);
* the closed-loop energy E_p of eq. 54 (plant energy − link gravity potential + ½ eᵀk1e,
  sampled every 0.5 s) at 10 s and at the end, and its trend: the log-slope of E_p over
  10-20 s [1/s] (twice the amplitudes' growth rate while the loop is linear);
* the sustained growth `flexbeam sil` reports (`flexbeam_controller.growth` on |u(t, l)|):
  onset, detection, envelope rate;
* the linear prediction: the largest real part of the poles of the sampled loop with one
  period of delay (`sampled_closed_loop_poles`, k3 drops out of it);
* for the rows run with a probe on `Controller.torque` (Python path): the largest gain
  ‖∂τ/∂τ_est‖ of the k3 term's algebraic loop as the law closes it, and the controller's
  time per call.

The algebraic loop: F̂ depends on the torque τ_est the observer's accelerations used, and
eq. 51's k3 term makes τ depend on F̂. The runner passes τ_est, and the raw law solves the loop
at each sample (``solved``: F̂ affine in τ through J = ∂F̂/∂τ); ``previous`` drops τ_est, so
the law uses F̂ as estimated, i.e. closes the loop with the previous sample's torque (a
fixed-point iteration across samples, gain 2 ‖k3 ∘ θ̇‖ ‖Jᵀ F̂‖). The filtered default closes it
with the previous sample's F̄ too: the current F̂ enters with weight a = 1 − e^{−2π f_c T}, gain
2 a ‖k3 ∘ θ̇‖ ‖Jᵀ F̄‖.

Usage::

    python benchmarks/long_run_stability.py [--duration 30] [--quick] [--only LABEL_PART]

``--quick`` skips the two 20 kHz raw-law rows (Python path, ≈ 3 min each on an idle core).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
import math
import os
import time
from typing import Any

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np

from flexbeam_bringup.sil import BeamSource, ClosedLoop
from flexbeam_bringup.summary import RunSummary, SummaryTracker
from flexbeam_controller.controller import Controller
from flexbeam_controller.design.poles import sampled_closed_loop_poles
from flexbeam_controller.growth import TIP_FLOOR_M, GrowthDetector
from flexbeam_msgs_py.params.schema import load_parameters

NO_K3 = 'controller.k3:=[0.0, 0.0, 0.0]'
RAW = 'controller.k3_filter_hz:=0.0'
FAST = 'sim.rate_hz:=20000'
#: Seconds between two samples of E_p.
ENERGY_EVERY_S = 0.5
#: End of the default run's linear phase (|u(t,l)| ≈ 1 mm; the k3 term takes over at ≈ 23 s).
LINEAR_UNTIL_S = 20.0


@dataclass(frozen=True)
class Case:
    """One row: label, overrides, beam source, how the k3 loop is closed, probe, duration."""

    label: str
    overrides: tuple[str, ...]
    beam_source: BeamSource = 'observer'
    loop: str = 'solved'        # 'solved' (τ_est passed) or 'previous' (τ_est dropped)
    probe: bool = False         # wrap Controller.torque (forces the Python path)
    slow: bool = False          # skipped by --quick
    duration: float | None = None  # None: --duration


CASES = (
    Case('**default**: 1 kHz, k3 = 10, F̂ filtered 2 Hz, observer', (), probe=True),
    Case('default, true beam state', (), 'truth'),
    Case('PD + G (k3 = 0)', (NO_K3,)),
    Case('PD + G (k3 = 0), 60 s', (NO_K3,), duration=60.0),
    Case('raw k3 (filter off), loop solved, 1 kHz', (RAW,)),
    Case('20 kHz, F̂ filtered 2 Hz', (FAST,)),
    Case('20 kHz, raw k3, loop solved', (FAST, RAW), probe=True, slow=True),
    Case('20 kHz, raw k3, loop closed with the previous sample', (FAST, RAW), loop='previous',
         probe=True, slow=True),
    Case('beam.damping_ratio 5e-4', ('beam.damping_ratio:=0.0005',)),
    Case('beam.damping_ratio 0.001', ('beam.damping_ratio:=0.001',)),
    Case("beam.damping_ratio 0.005 (physical preset's)", ('beam.damping_ratio:=0.005',)),
    Case('damping variant (k3 = 10 filtered)', ('controller.variant:=damping',)),
    Case('damping variant, 60 s', ('controller.variant:=damping',), duration=60.0),
    Case('beam.modes 5', ('beam.modes:=5',)),
)


class _Probe(SummaryTracker):
    """The summary tracker, plus E_p and θ every ENERGY_EVERY_S from the loop's plant."""

    def __init__(self, loop: ClosedLoop) -> None:
        super().__init__(loop.controller.theta_d)
        self.loop = loop
        self.samples: list[tuple[float, float, np.ndarray]] = []
        self.first_saturation: float | None = None  # first sample time with a clamp so far
        self._next = 0.0

    def observe(self, t: float, theta: Any, theta_hat: Any, tip: float,
                root_shear: float) -> None:
        super().observe(t, theta, theta_hat, tip, root_shear)
        self._energy()

    def observe_many(self, t: Any, theta: Any, theta_hat: Any, tip: Any, root_shear: Any,
                     stepped: bool = False) -> None:
        super().observe_many(t, theta, theta_hat, tip, root_shear, stepped)
        self._energy()

    def _energy(self, force: bool = False) -> None:
        # The plant's state is the last observed sample's on both paths.
        plant = self.loop.plant
        if plant.t < self._next - 1e-9 and not force:
            return
        self._next = plant.t + ENERGY_EVERY_S
        m, ctl, x = self.loop.plant_model, self.loop.controller, plant.state
        e = x[:3] - ctl.theta_d
        energy = (m.energy(x) - m.potential_energy(x[:3], np.zeros(m.n_modes))
                  + 0.5 * float(e @ (ctl.k1 * e)))
        self.samples.append((plant.t, energy, x[:3].copy()))
        if self.first_saturation is None and ctl.saturation_count:
            self.first_saturation = plant.t


@dataclass
class _TorqueProbe:
    """Wraps Controller.torque: the k3 loop's gain as the law closes it, and its time."""

    controller: Controller
    drop_estimate_torque: bool
    gain: float = 0.0           # max over the run
    gain_linear: float = 0.0    # max up to LINEAR_UNTIL_S
    seconds: float = 0.0
    calls: int = 0
    _torque: Callable[..., Any] = field(init=False)
    # What a controller node sees: the estimate's tip |û(t, l)|, watched as the runner does.
    estimate_growth: GrowthDetector = field(
        default_factory=lambda: GrowthDetector(TIP_FLOOR_M))

    def __post_init__(self) -> None:
        self._torque = self.controller.torque
        self.controller.torque = self  # type: ignore[method-assign]

    def __call__(self, estimate: Any, theta: Any, dtheta: Any, t: float | None = None,
                 estimate_torque: Any = None) -> Any:
        ctl = self.controller
        self.estimate_growth.update(estimate.t, abs(estimate.tip_deflection))
        used = None if self.drop_estimate_torque else estimate_torque
        start = time.perf_counter()
        tau = self._torque(estimate, theta, dtheta, t=t, estimate_torque=used)
        self.seconds += time.perf_counter() - start
        self.calls += 1
        if ctl.k3.any():
            # F̂ (or F̄) carries τ_est: ∂τ/∂τ_est = −(k3 ∘ θ̇) 2 a F̄ᵀ J, rank one (the gain
            # of the iteration across samples; the solved law removes it).
            weight = ctl.k3_filter_gain if ctl.k3_filter_gain > 0.0 else 1.0
            load = (ctl._filtered_load if ctl.k3_filter_gain > 0.0
                    else np.asarray(estimate.joint_load))
            if load is not None and np.isfinite(load).all():
                sens = ctl.load_sensitivity(np.asarray(theta), np.asarray(estimate.q))
                gain = (2.0 * weight * float(np.linalg.norm(ctl.k3 * np.asarray(dtheta)))
                        * float(np.linalg.norm(sens.T @ load)))
                self.gain = max(self.gain, gain)
                if estimate.t <= LINEAR_UNTIL_S:
                    self.gain_linear = max(self.gain_linear, gain)
        return tau


def _max_sampled_rate(loop: ClosedLoop) -> float:
    poles = sampled_closed_loop_poles(loop.plant_model, loop.controller, loop.rate_hz)
    return float(np.max(poles.real))


def _trend(samples: list[tuple[float, float, np.ndarray]]) -> float:
    t = np.array([s[0] for s in samples])
    energy = np.array([s[1] for s in samples])
    window = (t >= 10.0) & (t <= 20.0) & (energy > 0.0)
    if window.sum() < 3:
        return math.nan
    return float(np.polyfit(t[window], np.log(energy[window]), 1)[0])


def _energy_at(samples: list[tuple[float, float, np.ndarray]], when: float) -> float:
    return min(samples, key=lambda s: abs(s[0] - when))[1]


def run_case(case: Case, duration: float) -> dict[str, Any]:
    """Run one row; return its figures."""
    params = load_parameters(None, list(case.overrides))
    loop = ClosedLoop(params, case.beam_source)
    probe = (_TorqueProbe(loop.controller, case.loop == 'previous') if case.probe
             or case.loop == 'previous' else None)
    loop.python_loop = probe is not None  # the probe sees every torque call
    tracker = _Probe(loop)
    start = time.perf_counter()
    summary: RunSummary = loop.run(case.duration or duration, tracker=tracker)
    wall = time.perf_counter() - start
    tracker._energy(force=True)
    return {
        'label': case.label, 'summary': summary, 'wall': wall,
        'compiled': loop.compiled_loop_used(), 'samples': tracker.samples,
        'saturated_from': tracker.first_saturation,
        'e10': _energy_at(tracker.samples, 10.0), 'e_end': tracker.samples[-1][1],
        'trend': _trend(tracker.samples), 'linear': _max_sampled_rate(loop),
        'gain': None if probe is None or probe.gain == 0.0 else (probe.gain_linear, probe.gain),
        'us_per_call': None if probe is None else 1e6 * probe.seconds / max(probe.calls, 1),
        'estimate_growth': None if probe is None else probe.estimate_growth.event,
    }


def _growth(summary: RunSummary) -> str:
    if summary.growth_onset_s is None or summary.growth_rate_per_s is None:
        return 'none'
    return (f'{summary.growth_onset_s:.0f} / {summary.growth_detected_s:.0f} s, '
            f'{summary.growth_rate_per_s:+.2f} 1/s')


def table(rows: list[dict[str, Any]]) -> str:
    """Return the Markdown table of the rows."""
    head = ('| variant | T [s] | final ‖θ − θd‖ [rad] | max abs u(t,l) [mm] | '
            'final abs u(t,l) [mm] | saturated periods (from ≈ [s]) | E_p(10 s) [J] | '
            'E_p(end) [J] | E_p trend 10-20 s [1/s] | growth onset / detected, rate | '
            'linear max Re λ [1/s] | k3 loop gain, max 0-20 s / run | controller µs/call | '
            'wall [s] |')
    lines = [head, '|' + '---|' * head.count(' | ') + '---|']
    for r in rows:
        s = r['summary']
        gain = '—' if r['gain'] is None else '{:.3g} / {:.3g}'.format(*r['gain'])
        cost = '—' if r['us_per_call'] is None else f"{r['us_per_call']:.0f}"
        path = '' if r['compiled'] else ' (Python)'
        since = '' if r['saturated_from'] is None else f" ({r['saturated_from']:.1f})"
        lines.append(
            f"| {r['label']} | {s.simulated_time_s:.0f} | {s.final_error_rad:.3g} | "
            f"{1e3 * s.max_tip_deflection_m:.3g} | {1e3 * s.final_tip_deflection_m:.3g} | "
            f"{s.saturation_count}{since} | {r['e10']:.3g} | {r['e_end']:.3g} | "
            f"{r['trend']:+.2f} | "
            f"{_growth(s)} | {r['linear']:+.3f} | {gain} | {cost} | {r['wall']:.1f}{path} |")
    return '\n'.join(lines) + '\n'


def _theta_gap(rows: list[dict[str, Any]], a: str, b: str) -> float | None:
    # max ‖θ_a − θ_b‖ at the common 0.5 s samples of two rows (labels containing a and b).
    found = [r for r in rows if a in r['label']], [r for r in rows if b in r['label']]
    if not (found[0] and found[1]):
        return None
    sa, sb = found[0][0]['samples'], found[1][0]['samples']
    n = min(len(sa), len(sb))
    return max(float(np.linalg.norm(sa[k][2] - sb[k][2])) for k in range(n))


def _bisect(stable: Callable[[float], bool], low: float, high: float) -> float:
    # The boundary between an unstable ``low`` and a stable ``high`` (30 halvings).
    for _ in range(30):
        middle = 0.5 * (low + high)
        low, high = (low, middle) if stable(middle) else (middle, high)
    return high


def stability_margins() -> tuple[float, float]:
    """Return the least ζ and the least sim.rate_hz that make the sampled default loop stable."""

    def stable(overrides: list[str]) -> bool:
        loop = ClosedLoop(load_parameters(None, overrides))
        return _max_sampled_rate(loop) < 0.0

    zeta = _bisect(lambda z: stable([f'beam.damping_ratio:={z!r}']), 0.0, 1e-3)
    rate = _bisect(lambda r: stable([f'sim.rate_hz:={r!r}']), 1000.0, 20000.0)
    return zeta, rate


def main() -> None:
    """Run the cases and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--quick', action='store_true', help='skip the 20 kHz raw-law rows')
    parser.add_argument('--only', default=None, help='rows whose label contains this')
    args = parser.parse_args()
    rows = []
    for case in CASES:
        if (args.quick and case.slow) or (args.only and args.only not in case.label):
            continue
        rows.append(run_case(case, args.duration))
        print(f'done: {case.label} ({rows[-1]["wall"]:.1f} s)', flush=True)
    print()
    print(table(rows), end='')
    for r in rows:
        if r['estimate_growth'] is not None:
            print(f"\n{r['label']}: the estimate's |û(t,l)| (a node's view): "
                  f"{r['estimate_growth'].message('|û(t,l)|', 'm')}")
    zeta, rate = stability_margins()
    print(f'\nsampled loop stable (linearised, true states) from beam.damping_ratio '
          f'{zeta:.3g} (at 1 kHz) or from sim.rate_hz {rate:.4g} (undamped)')
    gap = _theta_gap(rows, 'raw k3, loop solved', 'previous sample')
    if gap is not None:
        print(f'\n20 kHz raw law, loop solved against closed with the previous sample: '
              f'max ‖Δθ‖ = {gap:.3g} rad (0.5 s samples)')


if __name__ == '__main__':
    main()
