"""Fault and model-mismatch tables of docs/robustness.md, from runs of ``flexbeam sil``.

Each case is one ``flexbeam sil`` run of the paper scenario (10 s by default) with one fault, all
the faults of ``realistic.yaml``, or a wrong design model in the observer and controller.
It reports the observer error and the final tracking error from the run's summary JSON, and the
tip-estimate error from its bag. Run from the repository root::

    python benchmarks/robustness_table.py               # print both tables (Markdown)
    python benchmarks/robustness_table.py --write       # also update docs/robustness.md

The cases run one after another by default (the machine is shared); ``--jobs 2`` runs two at a
time.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
import dataclasses
from dataclasses import dataclass
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile

import numpy as np

from flexbeam_msgs_py.params.files import preset_params_file
from flexbeam_observer.bag_series import read_series

ROOT = Path(__file__).resolve().parents[1]
REALISTIC = preset_params_file('realistic')
DOCS = (ROOT / 'docs' / 'robustness.md', ROOT / 'README.md')
"""The files whose ``<!-- table:NAME -->`` blocks ``--write`` updates."""
STEADY_FROM_S = 5.0
"""Start of the window over which the steady tip-estimate error is averaged [s]."""

NOISE = 'faults.position_noise_std:=[1.0e-5, 1.0e-5, 1.0e-5]'
ENCODER = 'faults.encoder_counts_per_rev:=1048576'
DIFFERENCE = 'faults.velocity_from_difference:=true'


@dataclass(frozen=True)
class Case:
    """One run: a label, an optional params file and ``-p`` overrides."""

    label: str
    overrides: tuple[str, ...] = ()
    params_file: Path | None = None


K3_OFF = 'controller.k3:=[0.0, 0.0, 0.0]'
BASE = ('controller.variant:=damping', K3_OFF)
"""The base law of the tables: the ``damping`` variant without the k3 term.

It puts the observer in the loop (its first-mode estimate q̂1, q̂̇1 feeds the beam damping
term), so faults and a wrong design model reach the tracking. With the paper's k3 = 10 the
sampled loop diverges with or without faults (docs/controller.md, "Finding"), which would
hide every fault's effect; the reference rows show it, and PD + G (k3 = 0, observer not in the
loop) for comparison."""


def base(label: str, *overrides: str, params_file: Path | None = None) -> Case:
    """Return a case on the base law."""
    return Case(label, (*BASE, *overrides), params_file)


FAULT_CASES = (
    Case('ref: paper law (k3 = 10), no faults'),
    Case('ref: paper law (k3 = 10), realistic.yaml, undamped beam',
         ('beam.damping_ratio:=0.0',), REALISTIC),
    Case('ref: PD + G (k3 = 0), no faults', (K3_OFF,)),
    Case('ref: PD + G (k3 = 0), realistic.yaml, undamped beam',
         (K3_OFF, 'beam.damping_ratio:=0.0'), REALISTIC),
    base('none'),
    base('θ noise σ = 1e-5 rad', NOISE),
    base('20-bit quantisation', ENCODER),
    base('encoder: noise + 20 bit + differenced θ̇', NOISE, ENCODER, DIFFERENCE),
    base('measurement delay 1 period', 'faults.measurement_delay_periods:=1'),
    base('0.1 % JointStates dropped', 'faults.drop_probability:=0.001'),
    base('torque delay 1 period', 'faults.torque_delay_periods:=1'),
    base('actuator limits 150/60/15 N m', 'faults.actuator_torque_limits:=[150.0, 60.0, 15.0]'),
    base('all faults of realistic.yaml, undamped paper beam', 'beam.damping_ratio:=0.0',
         params_file=REALISTIC),
    base('**all: realistic.yaml (0.5 % beam damping)**', params_file=REALISTIC),
    base(
        'stress: σ 1e-4 rad, 16 bit, delays 3 + 3, 5 % drops in bursts of 10',
        'faults.position_noise_std:=[1.0e-4, 1.0e-4, 1.0e-4]',
        'faults.encoder_counts_per_rev:=65536',
        DIFFERENCE,
        'faults.measurement_delay_periods:=3',
        'faults.torque_delay_periods:=3',
        'faults.drop_probability:=0.005',
        'faults.drop_burst_length:=10',
    ),
    base(
        'stress: actuator limits 110/30/4 N m (bind)',
        'faults.actuator_torque_limits:=[110.0, 30.0, 4.0]',
    ),
)

_NOMINAL = {'flexural_rigidity': 20.0, 'linear_density': 0.5, 'length': 1.0}
_SYMBOL = {'flexural_rigidity': 'EI', 'linear_density': 'ρK', 'length': 'l'}

MISMATCH_CASES = (
    base('none (design model = plant)'),
    *(
        base(f'{_SYMBOL[name]} {factor - 1:+.0%}', f'observer.beam.{name}:={factor * value:.6g}')
        for name, value in _NOMINAL.items()
        for factor in (0.7, 0.9, 1.1, 1.3)
    ),
    base(
        'physical plant, paper design model',
        'model.preset:=physical',
        'observer.model.preset:=paper',
    ),
    base(
        'physical plant, physical design model, G with the beam weight',
        'model.preset:=physical',
        'controller.gravity:=matched',
    ),
)


@dataclass(frozen=True)
class Result:
    """Figures of one run (None where the run failed)."""

    case: Case
    summary: dict[str, object] | None
    tip_error_rms_m: float | None
    tip_error_max_m: float | None
    error: str = ''


def case_key(case: Case, duration: float) -> str:
    """File name of a case's cached figures: what was run, not how it is labelled."""
    params_file = '' if case.params_file is None else case.params_file.name
    text = ' '.join([f'{duration:g}s', params_file, *case.overrides])
    return re.sub(r'[^A-Za-z0-9.=_-]+', '_', text).strip('_')[:150]


def run_case(
    case: Case, duration: float, workdir: Path, cache: Path, cached_only: bool = False
) -> Result:
    """Run ``flexbeam sil`` for one case and collect its figures (cached in ``cache``)."""
    cached = cache / f'{case_key(case, duration)}.json'
    if cached.is_file():
        return Result(case, **json.loads(cached.read_text()))
    if cached_only:
        return Result(case, None, None, None, 'not run')
    result = _run(case, duration, workdir)
    if result.summary is not None:
        fields = {
            'summary': result.summary,
            'tip_error_rms_m': result.tip_error_rms_m,
            'tip_error_max_m': result.tip_error_max_m,
        }
        cached.write_text(json.dumps(fields, indent=1))
    return result


def _run(case: Case, duration: float, workdir: Path) -> Result:
    slug = case_key(case, duration)
    bag = workdir / f'bag_{slug}'
    summary_path = workdir / f'{slug}.json'
    command = [
        sys.executable,
        '-m',
        'flexbeam_bringup.cli',
        'sil',
        '--no-progress',
        '--duration',
        str(duration),
        '--bag',
        str(bag),
        '--summary-json',
        str(summary_path),
    ]
    if case.params_file is not None:
        command += ['--params-file', str(case.params_file)]
    for override in case.overrides:
        command += ['-p', override]
    # One BLAS thread per run: the runs themselves are the parallelism (--jobs).
    env = {**os.environ, 'OMP_NUM_THREADS': '1', 'OPENBLAS_NUM_THREADS': '1'}
    done = subprocess.run(command, capture_output=True, text=True, check=False, cwd=ROOT, env=env)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ['no message'])[-1]
        return Result(case, None, None, None, f'exit {done.returncode}: {last}')
    summary = json.loads(summary_path.read_text())
    series = read_series(bag)
    rms = peak = None
    if series.truth_tip is not None and series.estimate_tip is not None:
        truth, estimate = series.truth_tip, series.estimate_tip
        # Estimates are stamped with their sample's time, which a measurement delay moves
        # off the truth's field-rate grid: compare with the truth interpolated there.
        inside = (estimate.t >= truth.t[0]) & (estimate.t <= truth.t[-1])
        stamps = estimate.t[inside]
        error = np.abs(estimate.values[inside] - np.interp(stamps, truth.t, truth.values))
        steady = stamps >= STEADY_FROM_S
        if steady.any():
            rms = float(np.sqrt(np.mean(error[steady] ** 2)))
        peak = float(error.max()) if error.size else None
    return Result(case, summary, rms, peak)


def _fmt(value: object, scale: float = 1.0, digits: int = 3) -> str:
    if value is None:
        return 'n/a'
    number = float(value) * scale  # type: ignore[arg-type]
    return f'{number:.{digits}g}'


def table(results: Sequence[Result]) -> str:
    """Markdown table of the results."""
    head = (
        '| case | ‖θ̂ − θ‖ at 4 s [rad] | ‖θ̂ − θ‖ at end [rad] | '
        f'\\|û − u\\|(l) RMS ≥ {STEADY_FROM_S:g} s [mm] | max \\|û − u\\|(l) [mm] | '
        'max \\|u(l)\\| [mm] | final \\|u(l)\\| [mm] | final ‖θ − θd‖ [rad] | '
        'dropped | actuator sat. |\n' + '|---' * 10 + '|\n'
    )
    rows = []
    for r in results:
        if r.summary is None:
            rows.append(f'| {r.case.label} | {r.error} |' + ' |' * 8)
            continue
        s = r.summary
        rows.append(
            f'| {r.case.label} | {_fmt(s.get("observer_error_rad_4s"))} '
            f'| {_fmt(s.get("observer_error_rad_final"))} '
            f'| {_fmt(r.tip_error_rms_m, 1e3)} | {_fmt(r.tip_error_max_m, 1e3)} '
            f'| {_fmt(s.get("max_tip_deflection_m"), 1e3)} '
            f'| {_fmt(s.get("final_tip_deflection_m"), 1e3)} '
            f'| {_fmt(s.get("final_error_rad"))} '
            f'| {s.get("dropped_samples", "n/a")} | {s.get("actuator_saturation_count", "n/a")} |'
        )
    return head + '\n'.join(rows) + '\n'


def run_all(
    cases: Sequence[Case], duration: float, jobs: int, cache: Path, cached_only: bool = False
) -> list[Result]:
    """Run the cases (``jobs`` at a time) in a scratch directory; equal runs only once."""
    unique = {(case.overrides, case.params_file): case for case in cases}
    cache.mkdir(parents=True, exist_ok=True)
    with (
        tempfile.TemporaryDirectory(prefix='flexbeam_robustness_') as tmp,
        ThreadPoolExecutor(max_workers=jobs) as pool,
    ):
        runs = pool.map(
            lambda case: run_case(case, duration, Path(tmp), cache, cached_only), unique.values()
        )
        done = dict(zip(unique, runs, strict=True))
    return [
        dataclasses.replace(done[(case.overrides, case.params_file)], case=case) for case in cases
    ]


def write_section(text: str, name: str, body: str, path: Path) -> str:
    """Replace the block between ``<!-- table:NAME -->`` markers in ``text`` (of ``path``)."""
    start, end = f'<!-- table:{name} -->', f'<!-- /table:{name} -->'
    pattern = re.compile(re.escape(start) + '.*?' + re.escape(end), re.DOTALL)
    if not pattern.search(text):
        msg = f'{path} has no {start} ... {end} block'
        raise SystemExit(msg)
    return pattern.sub(lambda _: f'{start}\n{body}{end}', text)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=10.0, help='simulated time [s]')
    parser.add_argument('--jobs', type=int, default=1, help='runs at a time')
    parser.add_argument('--write', action='store_true',
                        help='update the tables in docs/robustness.md and README.md')
    parser.add_argument('--only', choices=('faults', 'mismatch'), help='one table only')
    parser.add_argument(
        '--cache',
        type=Path,
        default=Path(tempfile.gettempdir()) / 'flexbeam_robustness_cache',
        help='figures of finished runs, reused by the next call (delete to rerun)',
    )
    parser.add_argument(
        '--cached-only', action='store_true', help='tabulate the cached runs, run nothing'
    )
    args = parser.parse_args(argv)
    texts = {path: path.read_text() for path in DOCS} if args.write else {}
    tables = [
        (name, cases)
        for name, cases in (('faults', FAULT_CASES), ('mismatch', MISMATCH_CASES))
        if args.only in (None, name)
    ]
    cases = [case for _, group in tables for case in group]
    results = run_all(cases, args.duration, args.jobs, args.cache, args.cached_only)
    for name, cases in tables:
        body = table(results[: len(cases)])
        results = results[len(cases) :]
        print(f'## {name}\n\n{body}')
        for path, text in texts.items():
            texts[path] = write_section(text, name, body, path)
    for path, text in texts.items():
        path.write_text(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
