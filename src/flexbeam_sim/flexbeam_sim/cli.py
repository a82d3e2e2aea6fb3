"""``flexbeam modes``: natural frequencies of the beam, clamped to the locked arm and coupled.

Per assumed mode: clamped to the locked arm, the Euler–Bernoulli value
(β_n l)² √(EI/(ρK l⁴)) / 2π with the relative error, and coupled with the arm free
(unactuated, no gravity) at ``--pose`` (default ``controller.target_positions``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
import json
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import eigh

from flexbeam_msgs_py.params.overrides import add_parameter_options, parameters_from_args
from flexbeam_sim.model import ArmBeamModel, ModelParams

FloatArray = NDArray[np.float64]

# β_n l of the clamped-free beam to 9 digits (e.g. Blevins, Formulas for Natural Frequency and
# Mode Shape, table 8-1); beyond n = 4, (2n − 1)π/2 is exact to better than 1e-7 relative.
TABULATED_BETA = (1.87510407, 4.69409113, 7.85475744, 10.99554073)

ModesExtension = Callable[[Mapping[str, Any]], tuple[str, Any, str]]
MODES_EXTENSIONS: list[ModesExtension] = []
"""Extra results of ``flexbeam modes`` from higher layers (e.g. the controller's closed-loop
poles): each is called with the loaded parameters and returns (JSON key, JSON-able value,
text block for the table output). The sim package cannot import them, so they register here."""


def analytical_betas(n_modes: int) -> FloatArray:
    """Return β_n l (N,) of the clamped-free beam: the tabulated values, then (2n − 1)π/2."""
    n = np.arange(1, n_modes + 1)
    betas = (2 * n - 1) * np.pi / 2
    k = min(n_modes, len(TABULATED_BETA))
    betas[:k] = TABULATED_BETA[:k]
    return betas


def coupled_free_frequencies(model: ArmBeamModel, pose: FloatArray) -> FloatArray:
    """ω_j [rad/s] with the arm free at θ (τ = 0, g = 0): K v = λ (m_q I − M_θqᵀ M_θθ⁻¹ M_θq) v."""
    mass = model.mass_matrix(pose, np.zeros(model.n_modes)).real
    m_tt, m_tq = mass[:3, :3], mass[:3, 3:]
    m_eff = mass[3:, 3:] - m_tq.T @ np.linalg.solve(m_tt, m_tq)
    lam = eigh(np.diag(model.K), m_eff, eigvals_only=True)
    result: FloatArray = np.sqrt(lam)
    return result


def modes_report(model: ArmBeamModel, pose: Sequence[float] | FloatArray) -> dict[str, Any]:
    """Collect the clamped, analytical and coupled frequencies [Hz] of a model at pose θ [rad]."""
    theta = np.asarray(pose, dtype=np.float64)
    prm = model.params
    scale = np.sqrt(prm.flexural_rigidity / (prm.linear_density * prm.beam_length**4))
    analytical = analytical_betas(model.n_modes) ** 2 * scale / (2 * np.pi)
    clamped = model.clamped_frequencies(theta) / (2 * np.pi)
    coupled = coupled_free_frequencies(model, theta) / (2 * np.pi)
    return {
        'modes': list(range(1, model.n_modes + 1)),
        'clamped_hz': clamped.tolist(),
        'analytical_hz': analytical.tolist(),
        'relative_error': ((clamped - analytical) / analytical).tolist(),
        'coupled_free_hz': coupled.tolist(),
        'pose': theta.tolist(),
    }


def format_report(report: Mapping[str, Any]) -> str:
    """Render a ``modes_report`` as a text table."""
    lines = [
        f"beam modes; arm locked (clamped) or free (coupled) at θ = {report['pose']} rad",
        (f"{'mode':>4} {'clamped [Hz]':>14} {'analytical [Hz]':>16} {'rel. error':>11} "
         f"{'coupled free [Hz]':>18}"),
    ]
    for j, fc, fa, err, ff in zip(report['modes'], report['clamped_hz'],
                                   report['analytical_hz'], report['relative_error'],
                                   report['coupled_free_hz'], strict=True):
        lines.append(f'{j:>4} {fc:>14.6f} {fa:>16.6f} {err:>11.2e} {ff:>18.6f}')
    return '\n'.join(lines)


def _pose(text: str) -> tuple[float, float, float]:
    values = [float(v) for v in text.split(',')]
    if len(values) != 3:
        msg = f'--pose needs three comma-separated angles, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return values[0], values[1], values[2]


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``modes`` to the ``flexbeam`` dispatcher."""
    parser = subparsers.add_parser(
        'modes', help='natural frequencies of the beam (clamped, analytical, coupled)',
        description=__doc__.split('\n', 1)[0] if __doc__ else None)
    add_parameter_options(parser)
    parser.add_argument('--pose', type=_pose, default=None, metavar='θ1,θ2,θ3',
                        help='pose [rad] (default controller.target_positions)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.set_defaults(func=run_modes)


def run_modes(args: argparse.Namespace) -> int:
    """Run ``flexbeam modes``; return 0."""
    params = parameters_from_args(args)
    model = ArmBeamModel(ModelParams.from_parameters(params))
    pose = args.pose if args.pose is not None else params['controller.target_positions']
    report = modes_report(model, pose)
    blocks = [format_report(report)]
    for extension in MODES_EXTENSIONS:
        key, value, text = extension(params)
        report[key] = value
        blocks.append(text)
    print(json.dumps(report) if args.json else '\n\n'.join(blocks))
    return 0
