"""The comparison table of docs/controller.md: PD + G, eq. 51 (observer / true beam), damping.

Runs the paper scenario (10 s, paper preset, 1 kHz, one period of delay) through the embedded
runner for each control law (eq. 51 raw, ``controller.k3_filter_hz: 0``, and with the k3
gain's F̂ low-passed) and prints a Markdown table: peak and final |u(t,l)|, peak root
shear |EI u'''(t,0)|, the time from which |u(t,l)| stays below 1 mm, final ‖θ − θd‖ and the
number of saturated control periods. Usage::

    PYTHONPATH=... python benchmarks/controller_comparison.py [--duration 10] [--json FILE]
        [--only LABEL_PART]
"""

import argparse
from dataclasses import asdict
import json
import os
from pathlib import Path

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from flexbeam_bringup.sil import ClosedLoop
from flexbeam_msgs_py.parameters import load_parameters

NO_K3 = 'controller.k3:=[0.0, 0.0, 0.0]'
RAW = 'controller.k3_filter_hz:=0.0'
#: (label, overrides, beam source)
CASES = (
    ('PD + G alone (k3 = 0)', [NO_K3], 'observer'),
    ('eq. 51 raw, observer F̂ (k3 = 10, Table 2)', [RAW], 'observer'),
    ('eq. 51 raw, true beam state (k3 = 10)', [RAW], 'truth'),
    ('eq. 51 raw, observer F̂ (k3 = 1)', [RAW, 'controller.k3:=[1.0, 1.0, 1.0]'], 'observer'),
    ('eq. 51 filtered 2 Hz, observer F̂ (k3 = 10)', ['controller.k3_filter_hz:=2.0'],
     'observer'),
    ('eq. 51 filtered 2 Hz, true beam state (k3 = 10)', ['controller.k3_filter_hz:=2.0'],
     'truth'),
    ('eq. 51 filtered 5 Hz, observer F̂ (k3 = 10)', ['controller.k3_filter_hz:=5.0'],
     'observer'),
    ('eq. 51 filtered 5 Hz, true beam state (k3 = 10)', ['controller.k3_filter_hz:=5.0'],
     'truth'),
    ('damping variant, observer (k3 = 0)', ['controller.variant:=damping', NO_K3], 'observer'),
    ('damping variant, true beam state (k3 = 0)', ['controller.variant:=damping', NO_K3],
     'truth'),
    ('damping variant, observer (k3 = 10, F̂ filtered 2 Hz)', ['controller.variant:=damping'],
     'observer'),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--json', type=Path, default=None)
    parser.add_argument('--only', default='', help='run only the laws whose label contains this')
    args = parser.parse_args()
    rows = []
    print('| control law | peak abs u(t,l) [mm] | final abs u(t,l) [mm] | peak root shear [N] '
          '| abs u(t,l) < 1 mm from [s] | final ‖e‖ [rad] | saturated periods |')
    print('|---|---|---|---|---|---|---|')
    for label, overrides, source in CASES:
        if args.only not in label:
            continue
        loop = ClosedLoop(load_parameters(None, overrides), beam_source=source)
        s = loop.run(args.duration)
        rows.append({'law': label, 'overrides': overrides, 'beam_source': source,
                     **asdict(s)})
        print(f'| {label} | {1e3 * s.max_tip_deflection_m:.3f} | '
              f'{1e3 * s.final_tip_deflection_m:.2e} | {s.max_root_shear_n:.3g} | '
              f'{s.tip_settle_time_s:.3f} | {s.final_error_rad:.2e} | {s.saturation_count} |',
              flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + '\n', encoding='utf-8')


if __name__ == '__main__':
    main()
