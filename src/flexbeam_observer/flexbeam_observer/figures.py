"""The paper's Figs. 2-8 as PNG files, drawn from a `RunSeries` (docs/evaluation.md, "Figures").

Figs. 3-5 add the error magnitude on a log scale below the signals, where the convergence the
paper claims shows. matplotlib (the ``plot`` extra) is used through its object API with the
Agg canvas only: no display, no pyplot state.
"""

from __future__ import annotations

from collections.abc import Callable
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.errors import FlexbeamError
from flexbeam_observer.series import BeamSeries, RunSeries, TimeSeries, WrenchSeries, beam_error

if TYPE_CHECKING:
    from matplotlib.figure import Figure

DPI = 100
"""Resolution of the PNG files [dots per inch]; 100 keeps each file well under 200 kB."""

SURFACE_ROWS = 500
"""Most time rows drawn in the surfaces of Figs. 6-7; 500 resolves the first beam mode
(≈ 4 Hz) over a 10 s run without aliasing."""

TRUTH_STYLE: dict[str, Any] = {'color': 'C0', 'linewidth': 1.4}
ESTIMATE_STYLE: dict[str, Any] = {'color': 'C3', 'linewidth': 1.1, 'linestyle': '--'}
MM_PER_M = 1e3


def require_matplotlib() -> None:
    """Raise a one-line `FlexbeamError` before the work when matplotlib is missing."""
    import importlib.util

    if importlib.util.find_spec('matplotlib') is None:
        msg = ("figures need matplotlib: pip install 'flexbeam[plot]' (or the distribution's "
               'python3-matplotlib)')
        raise FlexbeamError(msg)


def write_bag_figures(bag: str | Path, out_dir: str | Path) -> list[Path]:
    """Read a bag of the contract and write its figures to ``out_dir`` (``sil --plots``)."""
    from flexbeam_observer.bag_series import read_series

    return write_figures(read_series(bag), out_dir)


def write_figures(series: RunSeries, out_dir: str | Path) -> list[Path]:
    """Write each figure the series has data for into ``out_dir``; return the files, in order."""
    require_matplotlib()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    drawers: list[tuple[str, Callable[[RunSeries], Figure | None]]] = [
        ('fig2_joints.png', joints_figure),
        ('fig3_tip_deflection.png', tip_figure),
        ('fig4_root_strain.png', root_strain_figure),
        ('fig5_root_shear.png', root_shear_figure),
        ('fig6_deformation.png', deformation_figure),
        ('fig7_deformation_error.png', deformation_error_figure),
        ('fig8_torques.png', torque_figure),
    ]
    written = []
    for name, draw in drawers:
        figure = draw(series)
        if figure is None:
            continue
        path = out / name
        figure.savefig(path, dpi=DPI)
        written.append(path)
    return written


def _new_figure(width: float, height: float) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout='constrained')


def joints_figure(series: RunSeries) -> Figure:
    """Fig. 2: θ_i and θ̇_i (measured) with θ̂_i and dθ̂_i/dt (estimated), and θd if known."""
    fig = _new_figure(10.0, 7.0)
    axes = fig.subplots(3, 2, sharex=True)
    measured, estimate = series.joints, series.estimate_joints
    for i in range(3):
        j = i + 1
        ax_pos, ax_vel = axes[i, 0], axes[i, 1]
        ax_pos.plot(measured.t, measured.position[:, i], label=rf'$\theta_{j}$', **TRUTH_STYLE)
        if measured.velocity is not None:
            ax_vel.plot(measured.t, measured.velocity[:, i], label=rf'$\dot\theta_{j}$',
                        **TRUTH_STYLE)
        if estimate is not None:
            ax_pos.plot(estimate.t, estimate.position[:, i], label=rf'$\hat\theta_{j}$',
                        **ESTIMATE_STYLE)
            if estimate.velocity is not None:
                ax_vel.plot(estimate.t, estimate.velocity[:, i],
                            label=rf'$\dot{{\hat\theta}}_{j}$', **ESTIMATE_STYLE)
        if series.target is not None:
            ax_pos.axhline(float(series.target[i]), color='0.4', linewidth=0.9, linestyle=':',
                           label=rf'$\theta_{{{j}d}}$')
        ax_pos.set_ylabel(rf'$\theta_{j}$ [rad]')
        ax_vel.set_ylabel(rf'$\dot\theta_{j}$ [rad/s]')
        for ax in (ax_pos, ax_vel):
            ax.grid(True, alpha=0.3)
            ax.legend(loc='best', fontsize='small')
    axes[2, 0].set_xlabel('t [s]')
    axes[2, 1].set_xlabel('t [s]')
    fig.suptitle('Fig. 2  Joint angles and rates with their estimates')
    return fig


def _tip(beam: BeamSeries | None, tip: TimeSeries | None) -> TimeSeries | None:
    """u(t,l): the tip topic, else the last sample point of the beam cloud (r = l)."""
    if tip is not None:
        return tip
    if beam is not None:
        return TimeSeries(beam.t, beam.u[:, -1])
    return None


def _signal_with_error(title: str, ylabel: str, symbol: str, scale: float,
                       truth: TimeSeries | None, estimate: TimeSeries | None) -> Figure | None:
    """Signal and estimate on top; |estimate − truth| on a log axis below when both exist."""
    if truth is None and estimate is None:
        return None
    both = truth is not None and estimate is not None
    fig = _new_figure(9.0, 6.0 if both else 4.0)
    axes = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2]) if both else [fig.subplots()]
    top = axes[0]
    if truth is not None:
        top.plot(truth.t, scale * truth.values, label=f'${symbol}$', **TRUTH_STYLE)
    if estimate is not None:
        hat = symbol.replace('u', r'\hat{u}', 1)
        top.plot(estimate.t, scale * estimate.values, label=f'${hat}$', **ESTIMATE_STYLE)
    top.set_ylabel(ylabel)
    top.legend(loc='best')
    top.grid(True, alpha=0.3)
    if truth is not None and estimate is not None:
        error = scale * np.abs(np.interp(truth.t, estimate.t, estimate.values) - truth.values)
        bottom = axes[1]
        # Exact zeros (both at rest at t = 0) cannot be drawn on a log axis.
        bottom.semilogy(truth.t, np.where(error > 0.0, error, np.nan), color='k', linewidth=0.9)
        tilde = symbol.replace('u', r'\tilde{u}', 1)
        bottom.set_ylabel(f'$|{tilde}|$ ' + ylabel[ylabel.index('[') :])
        bottom.grid(True, which='both', alpha=0.3)
    axes[-1].set_xlabel('t [s]')
    fig.suptitle(title)
    return fig


def tip_figure(series: RunSeries) -> Figure | None:
    """Fig. 3: tip deflection u(t,l) and its estimate û(t,l) [mm]."""
    return _signal_with_error('Fig. 3  Tip deflection and its estimate', 'tip deflection [mm]',
                              'u(t,l)', MM_PER_M, _tip(series.truth_beam, series.truth_tip),
                              _tip(series.estimate_beam, series.estimate_tip))


def _wrench_part(wrench: WrenchSeries | None, part: str) -> TimeSeries | None:
    if wrench is None:
        return None
    return TimeSeries(wrench.t, wrench.moment if part == 'moment' else wrench.shear)


def root_strain_figure(series: RunSeries) -> Figure | None:
    """Fig. 4: root bending moment EI u''(t,0) (the paper's "strain force") and estimate."""
    return _signal_with_error("Fig. 4  Root strain: bending moment EI u''(t,0) at the clamp",
                              'bending moment [N m]', "EI\\,u''(t,0)", 1.0,
                              _wrench_part(series.truth_wrench, 'moment'),
                              _wrench_part(series.estimate_wrench, 'moment'))


def root_shear_figure(series: RunSeries) -> Figure | None:
    """Fig. 5: root shear force EI u'''(t,0) and estimate."""
    return _signal_with_error("Fig. 5  Root shear force EI u'''(t,0) at the clamp",
                              'shear force [N]', "EI\\,u'''(t,0)", 1.0,
                              _wrench_part(series.truth_wrench, 'shear'),
                              _wrench_part(series.estimate_wrench, 'shear'))


def _field_panels(fig: Figure, column: int, columns: int, beam_t: NDArray[np.float64],
                  r: NDArray[np.float64], u: NDArray[np.float64], limit: float,
                  symbol: str) -> None:
    """Draw a field in mm as a surface (the paper's view) above a t-r colour map of it, ±``limit``.

    The map's symmetric log scale (linear within 0.1 % of ``limit``) shows the ≈ 4 Hz ringing,
    the mode shape and the decay over decades that a surface alone hides.
    """
    from matplotlib.colors import Normalize, SymLogNorm
    from matplotlib.ticker import MaxNLocator

    scale = MM_PER_M * max(limit, float(np.finfo(float).tiny))
    stride = max(1, beam_t.size // SURFACE_ROWS)
    tt, rr = np.meshgrid(beam_t[::stride], r, indexing='ij')
    field = MM_PER_M * u[::stride]
    ax3 = fig.add_subplot(2, columns, column + 1, projection='3d')
    ax3.plot_surface(tt, rr, field, cmap='coolwarm', norm=Normalize(-scale, scale), linewidth=0,
                     antialiased=False, rcount=tt.shape[0], ccount=r.size)
    ax3.set_zlim(-scale, scale)
    ax3.xaxis.set_major_locator(MaxNLocator(5))  # tick labels of short runs would overlap
    ax3.set_xlabel('t [s]')
    ax3.set_ylabel('r [m]')
    ax3.set_zlabel(f'{symbol} [mm]')
    ax3.set_title(symbol)
    ax3.view_init(elev=25.0, azim=-60.0)
    ax2 = fig.add_subplot(2, columns, columns + column + 1)
    norm = SymLogNorm(linthresh=1e-3 * scale, vmin=-scale, vmax=scale, base=10)
    mesh = ax2.pcolormesh(tt, rr, field, cmap='coolwarm', norm=norm, shading='nearest')
    ax2.set_xlabel('t [s]')
    ax2.set_ylabel('r [m]')
    # Ticks at three decades below the peak and at 0; the labels near 0 would overlap.
    top = math.floor(math.log10(scale))
    decades = [10.0**k for k in range(top, top - 3, -1)]
    ticks = [*decades, 0.0, *(-d for d in reversed(decades))]
    fig.colorbar(mesh, ax=ax2, ticks=ticks, label=f'{symbol} [mm] (symmetric log scale)')


def deformation_figure(series: RunSeries) -> Figure | None:
    """Fig. 6: the deformation u(t,r) and its estimate û(t,r) [mm]."""
    beams = [(b, s) for b, s in ((series.truth_beam, '$u(t,r)$'),
                                 (series.estimate_beam, r'$\hat{u}(t,r)$')) if b is not None]
    if not beams:
        return None
    # One scale for both, so that û can be compared with u at a glance.
    limit = max(float(np.max(np.abs(b.u))) for b, _ in beams)
    fig = _new_figure(6.0 * len(beams), 8.0)
    for k, (beam, symbol) in enumerate(beams):
        _field_panels(fig, k, len(beams), beam.t, beam.r, beam.u, limit, symbol)
    fig.suptitle('Fig. 6  Deformation of the beam and its estimate')
    return fig


def deformation_error_figure(series: RunSeries) -> Figure | None:
    """Fig. 7: the error ũ(t,r) = û(t,r) − u(t,r) [mm] (needs both beams)."""
    truth, estimate = series.truth_beam, series.estimate_beam
    if truth is None or estimate is None:
        return None
    error = beam_error(truth, estimate)
    fig = _new_figure(7.0, 8.0)
    _field_panels(fig, 0, 1, truth.t, truth.r, error, float(np.max(np.abs(error))),
                  r'$\tilde{u}(t,r)$')
    fig.suptitle(r'Fig. 7  Deformation error $\tilde{u} = \hat{u} - u$ of the beam estimate')
    return fig


def torque_figure(series: RunSeries) -> Figure | None:
    """Fig. 8: the joint torques τ_i [N m] (applied effort, else the command)."""
    torque = series.applied_torque()
    if torque is None:
        return None
    fig = _new_figure(9.0, 6.0)
    axes = fig.subplots(3, 1, sharex=True)
    for i in range(3):
        axes[i].plot(torque.t, torque.values[:, i], color=f'C{i}', linewidth=1.1)
        axes[i].set_ylabel(rf'$\tau_{i + 1}$ [N m]')
        axes[i].grid(True, alpha=0.3)
    axes[2].set_xlabel('t [s]')
    fig.suptitle('Fig. 8  Joint torques (control input)')
    return fig
