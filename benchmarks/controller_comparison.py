"""The comparison table of docs/controller.md and README: PD + G, eq. 51, the damping variant.

Runs the paper scenario (10 s, paper preset, 1 kHz, one period of delay) through the embedded
runner for each control law (eq. 51 raw, ``controller.k3_filter_hz: 0``, and with the k3
gain's F̂ low-passed) and prints a Markdown table: peak and final |u(t,l)|, peak root
shear |EI u'''(t,0)|, the time from which |u(t,l)| stays below 1 mm, final ‖θ − θd‖, the time
from which ‖θ − θd‖ stays below 1 % of ‖θ(0) − θd‖, and the number of saturated control
periods. ``--write`` puts the table between the ``<!-- table:controllers -->`` markers of
README.md and docs/controller.md. Usage::

    PYTHONPATH=... python benchmarks/controller_comparison.py [--duration 10] [--json FILE]
        [--only LABEL_PART] [--write]
"""

import argparse
from dataclasses import asdict
import json
import os
from pathlib import Path
import re

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from damping_design import TracedLoop
import numpy as np

from flexbeam_controller.design.poles import settling_time
from flexbeam_msgs_py.params.schema import load_parameters

ROOT = Path(__file__).resolve().parents[1]
DOCS = (ROOT / 'README.md', ROOT / 'docs' / 'controller.md')
NO_K3 = 'controller.k3:=[0.0, 0.0, 0.0]'
RAW = 'controller.k3_filter_hz:=0.0'
#: First-mode gains without the washout (docs/controller.md, "What limits the first-mode design").
FIRST_MODE = ['controller.damping.modes:=1', 'controller.damping.washout_hz:=0.0',
              'controller.damping.position_gains:=[-817.43, 477.417, -154.272]',
              'controller.damping.velocity_gains:=[56.961, 17.697, 7.503]']
#: (label, overrides, beam source)
CASES = (
    ('PD + G alone (k3 = 0)', [NO_K3], 'observer'),
    ('eq. 51 raw, observer F̂ (k3 = 10, Table 2)', [RAW], 'observer'),
    ('eq. 51 raw, true beam state (k3 = 10)', [RAW], 'truth'),
    ('eq. 51 raw, observer F̂ (k3 = 1)', [RAW, 'controller.k3:=[1.0, 1.0, 1.0]'], 'observer'),
    ('**eq. 51 filtered 2 Hz (default), observer F̂ (k3 = 10)**',
     ['controller.k3_filter_hz:=2.0'], 'observer'),
    ('eq. 51 filtered 2 Hz, true beam state (k3 = 10)', ['controller.k3_filter_hz:=2.0'],
     'truth'),
    ('eq. 51 filtered 5 Hz, observer F̂ (k3 = 10)', ['controller.k3_filter_hz:=5.0'],
     'observer'),
    ('eq. 51 filtered 5 Hz, true beam state (k3 = 10)', ['controller.k3_filter_hz:=5.0'],
     'truth'),
    ('**damping variant, observer (k3 = 0)**', ['controller.variant:=damping', NO_K3],
     'observer'),
    ('damping variant, true beam state (k3 = 0)', ['controller.variant:=damping', NO_K3],
     'truth'),
    ('damping variant, observer (k3 = 10, F̂ filtered 2 Hz)', ['controller.variant:=damping'],
     'observer'),
    ('damping variant, first-mode gains without washout, observer (k3 = 0)',
     ['controller.variant:=damping', NO_K3, *FIRST_MODE], 'observer'),
)
HEADER = ('| control law | peak abs u(t,l) [mm] | final abs u(t,l) [mm] | peak root shear [N] '
          '| abs u(t,l) < 1 mm from [s] | final ‖e‖ [rad] | ‖e‖ < 1 % of ‖e(0)‖ from [s] '
          '| saturated periods |\n|---|---|---|---|---|---|---|---|')


def write_section(text: str, body: str, path: Path) -> str:
    """Replace the block between the ``<!-- table:controllers -->`` markers in ``text``."""
    start, end = '<!-- table:controllers -->', '<!-- /table:controllers -->'
    pattern = re.compile(re.escape(start) + '.*?' + re.escape(end), re.DOTALL)
    if not pattern.search(text):
        msg = f'{path} has no {start} ... {end} block'
        raise SystemExit(msg)
    return pattern.sub(lambda _: f'{start}\n{body}{end}', text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--json', type=Path, default=None)
    parser.add_argument('--only', default='', help='run only the laws whose label contains this')
    parser.add_argument('--write', action='store_true',
                        help='update the table blocks of README.md and docs/controller.md')
    args = parser.parse_args()
    rows = []
    lines = [HEADER]
    print(HEADER, flush=True)
    for label, overrides, source in CASES:
        if args.only not in label:
            continue
        params = load_parameters(None, overrides)
        loop = TracedLoop(params, beam_source=source)
        s = loop.run(args.duration)
        error = np.array(loop.error)
        settle = settling_time(error, float(params['sim.rate_hz']), 0.01 * float(error[0]))
        rows.append({'law': label, 'overrides': overrides, 'beam_source': source,
                     'error_settle_1pct_s': settle, **asdict(s)})
        never = ' (never)' if s.tip_settle_time_s >= args.duration else ''
        # Still above 1 % at the last sample: settling_time points past the run.
        settled = 'never' if settle > args.duration else f'{settle:.3f}'
        lines.append(f'| {label} | {1e3 * s.max_tip_deflection_m:.3f} | '
                     f'{1e3 * s.final_tip_deflection_m:.2e} | {s.max_root_shear_n:.3g} | '
                     f'{s.tip_settle_time_s:.3f}{never} | {s.final_error_rad:.2e} | '
                     f'{settled} | {s.saturation_count} |')
        print(lines[-1], flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + '\n', encoding='utf-8')
    if args.write:
        body = '\n'.join(lines) + '\n'
        for path in DOCS:
            path.write_text(write_section(path.read_text(), body, path))


if __name__ == '__main__':
    main()
