"""Closed-loop runs of the embedded runner with every sample's arrays kept, for the tests."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexbeam_bringup.recording import Recorder
from flexbeam_bringup.sil import BeamSource, ClosedLoop
from flexbeam_bringup.summary import RunSummary, SummaryTracker
from flexbeam_msgs_py.params.schema import Parameters, load_parameters


@dataclass
class Run:
    """Arrays of every sample t_k (k = 0 … K) of a run, and its summary."""

    params: Parameters
    loop: ClosedLoop
    summary: RunSummary
    t: np.ndarray
    x: np.ndarray          # true state [θ, q, θ̇, q̇], shape (K+1, 2(3+N))
    theta_hat: np.ndarray  # observer θ̂, shape (K+1, 3)
    tip: np.ndarray        # true u(t, l)
    command: np.ndarray    # τ computed at t_k
    held: np.ndarray       # τ held over [t_k, t_{k+1}]


class _RecordingLoop(ClosedLoop):
    """A ClosedLoop that keeps the arrays of each sample (the runner itself keeps none)."""

    python_loop = True

    def __init__(self, params: Parameters, beam_source: BeamSource) -> None:
        super().__init__(params, beam_source)
        self.rows: list[tuple[float, np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]] = []

    def _sample(self, k: int, recorder: Recorder | None, tracker: SummaryTracker) -> None:
        held = self.held.copy()
        super()._sample(k, recorder, tracker)
        assert self.estimate is not None
        self.rows.append((self.plant.t, self.plant.state.copy(), self.estimate.theta.copy(),
                          self.plant_model.tip_deflection(self.plant.state[3:self.plant_model.n_dof]),
                          self.command.copy(), held))


def run_loop(overrides: list[str], duration: float, beam_source: BeamSource = 'observer',
             bag: Path | None = None) -> Run:
    """Run the closed loop in-process (as ``flexbeam sil``) and keep every sample."""
    params = load_parameters(None, overrides)
    loop = _RecordingLoop(params, beam_source)
    recorder = None
    if bag is not None:
        recorder = Recorder(bag, overwrite=False, joints=loop.joints,
                            parameters_yaml=params.to_ros_yaml())
    try:
        summary = loop.run(duration, recorder)
    finally:
        if recorder is not None:
            recorder.close()
    t, x, theta_hat, tip, command, held = (np.array(col) for col in zip(*loop.rows, strict=True))
    return Run(params, loop, summary, t, x, theta_hat, tip, command, held)
