r"""Optional compiled (numba) closed loop: many periods of `flexbeam sil` in one call.

`flexbeam_bringup.sil.ClosedLoop` runs, per period k (its module docstring), the plant step
over [t_{k−1}, t_k] with the held torque, then the sample at t_k: the measured θ, θ̇ with the
held torque as effort, the observer update (eqs. 22-25), the controller law (eq. 51) and the
recording. In Python that is one call per component per period; this module runs K
consecutive periods in one compiled call on preallocated arrays and leaves the messages to the
caller, which packs and records them in bulk (``flexbeam_msgs_py.bag.cdr_rows``,
``Recorder.write_block``).

It calls the existing compiled pieces, it does not re-derive them: the plant's period
``flexbeam_sim.model.compiled.advance_period`` (RK4 sub-steps, finiteness, work τ·Δθ, energy)
and its force-summation root loads, the observer's ``flexbeam_observer.compiled.update_into``
(one `Observer.update`, with one scratch array per call), and the law of
`flexbeam_controller.compiled_law` (one `Controller.torque`). Around them it repeats, in the
same arithmetic, the bookkeeping of the Python objects: `BlowupMonitor.record`'s energy balance,
the sample stamps (t_k = k·dt, the observer's time decoded from the JointState's integer
nanoseconds), the observer's held torque and previous sample, and the `VelocityFilter` that
`Observer.update` advances at every sample.

Hand-over. What the kernel does not replicate ends the call before it, with every state as the
Python path would have it at that point; the caller then does that part in Python (and can
call the kernel again afterwards):

* reason 1, before a plant step: the step's state is not finite or its energy balance fails
  (the state is restored; `Plant.step` then raises the `PlantBlowupError`);
* reason 2, after a plant step, before the sample: the velocity filter needs a new transition
  matrix (the sample interval changed, e.g. the first update), or the observer's output is
  not finite (what `Observer.update` and `Controller.torque` then do is theirs).

numba's cache (``cache=True``) of a function watches only the function's own file, so
`kernel` drops this module's cache when a kernel it inlines changed
(`flexbeam_sim.model.compiled.drop_stale_cache`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_controller import compiled_law
from flexbeam_controller.controller import Controller
from flexbeam_observer import compiled as observer_kernel
from flexbeam_observer import velocity_filter
from flexbeam_observer.estimate import Estimate
from flexbeam_observer.observer import Observer
from flexbeam_sim import blowup
from flexbeam_sim.model import compiled
from flexbeam_sim.plant import Plant

FloatArray = NDArray[np.float64]

#: Reasons `run_periods` ends before its count (module docstring).
DONE, BEFORE_STEP, BEFORE_SAMPLE = 0, 1, 2

# Layouts of the small state vectors handed to the kernel (filled by flexbeam_bringup.sil):
# monitor = [E(0), rtol, atol, energy_every, ΣW, Σ|W|, steps] (BlowupMonitor);
# previous = [t̂, θ (3), θ̇ (3), τ (3)]: the observer's last accepted sample;
# velocity = [transition rows 0-1 (8), y (3), v (3), θ at the last sample (3), its dt].
MONITOR_SIZE, PREVIOUS_SIZE, VELOCITY_SIZE = 7, 10, 18


def _run_periods(pconsts: Any, pwork: Any, x: Any, held: Any, command: Any, plant_tau: Any,
                 monitor: Any, pack: Any, lgain: Any, scale: Any, xhat: Any, previous: Any,
                 velocity: Any, law: Any, gain: Any, lstate: Any, tip_row: Any, dt: float,
                 steps0: int, k0: int, count: int, stride: int, out_t: Any, out_tm: Any,
                 out_joint: Any, out_command: Any, out_estimate: Any, out_x: Any,
                 out_loads: Any, status: Any) -> None:
    # ``count`` periods k = k0 + 1 … k0 + count: plant step with the held torque, then the
    # sample at t_k (ClosedLoop.run / _sample). Per sample j: out_t = t_k, out_tm = the
    # observer's t̂_k, out_joint = [θ, θ̇, effort], out_command = τ_k, out_estimate = the
    # observer's output row, out_loads = [u(t,l), EI u''(t,0), EI u'''(t,0)], out_x = the
    # plant state at the field periods (k % stride == 0). status = [samples done, reason].
    size = x.shape[0]
    nd = size // 2
    # The observer's own discretisation (observer.beam.modes may differ from the plant's).
    osize = xhat.shape[0]
    ond = osize // 2
    info = np.zeros(3)
    backup = np.empty(size)
    sample = np.empty(19)
    q = np.empty(nd - 3)
    y_new = np.empty(3)
    v_new = np.empty(3)
    # The observer update's scratch, once per call (any contents: _update_into's contract).
    scratch = np.empty(_observer_work_size(ond - 3))
    every = int(monitor[3])
    for j in range(count):
        # --- Plant.step(held): the compiled period, then BlowupMonitor.record.
        for i in range(size):
            backup[i] = x[i]
        _advance(pconsts, pwork, x, held, info)
        ok = info[0] == 1.0
        work = monitor[4] + info[1]
        abs_work = monitor[5] + abs(info[1])
        steps = int(monitor[6]) + 1
        if ok and steps % every == 0:
            _, excess, bound = _energy_balance(info[2], monitor[0], work, abs_work, monitor[1],
                                               monitor[2])
            ok = np.isfinite(info[2]) and excess <= bound
        if not ok:
            for i in range(size):
                x[i] = backup[i]
            status[0], status[1] = j, BEFORE_STEP
            return
        monitor[4], monitor[5], monitor[6] = work, abs_work, steps
        for i in range(3):
            plant_tau[i] = held[i]
            held[i] = command[i]
        t = (steps0 + j + 1) * dt
        # --- The sample: the observer reads the stamp's integer nanoseconds back.
        tm = np.rint(t * 1e9) / 1e9
        h = tm - previous[0]
        if not abs(h - velocity[17]) <= 1e-9 * h:
            status[0], status[1] = j, BEFORE_SAMPLE
            return
        # VelocityFilter.update (run at every sample; the measured θ̇ is used).
        for i in range(3):
            y_new[i], v_new[i] = _filter_step(velocity[0:8], velocity[8 + i], velocity[11 + i],
                                              velocity[14 + i], x[i], h)
        # Observer.update: [h, θ_prev, θ̇_prev, τ_held, θ, θ̇, τ_estimate = τ_held].
        sample[0] = h
        for i in range(3):
            sample[1 + i] = previous[1 + i]
            sample[4 + i] = previous[4 + i]
            sample[7 + i] = previous[7 + i]
            sample[10 + i] = x[i]
            sample[13 + i] = x[nd + i]
            sample[16 + i] = previous[7 + i]
        row = out_estimate[j]
        _observer_update(pack, lgain, scale, sample, xhat, row, scratch)
        for i in range(row.shape[0]):
            if not np.isfinite(row[i]):
                status[0], status[1] = j, BEFORE_SAMPLE
                return
        for i in range(osize):
            xhat[i] = row[i]
        previous[0] = tm
        for i in range(3):
            previous[1 + i] = x[i]
            previous[4 + i] = x[nd + i]
            previous[7 + i] = held[i]
            velocity[8 + i], velocity[11 + i], velocity[14 + i] = y_new[i], v_new[i], x[i]
        # Controller.torque(estimate, θ, θ̇, t = t_k): the command held from t_{k+1} on.
        _torque(law, gain, lstate, x[0:3], x[nd:nd + 3], row[3:ond], row[ond + 3:osize],
                row[osize + ond + 2:osize + ond + 5], tm, t, command)
        # What the messages and the summary need.
        out_t[j], out_tm[j] = t, tm
        for i in range(3):
            out_joint[j, i], out_joint[j, 3 + i], out_joint[j, 6 + i] = x[i], x[nd + i], held[i]
            out_command[j, i] = command[i]
        for i in range(nd - 3):
            q[i] = x[3 + i]
        moment, shear = _root_loads(pconsts, pwork, x, plant_tau)
        out_loads[j, 0], out_loads[j, 1], out_loads[j, 2] = np.dot(tip_row, q), moment, shear
        if (k0 + j + 1) % stride == 0:
            for i in range(size):
                out_x[j, i] = x[i]
    status[0], status[1] = count, DONE


# The names the kernel calls; bound to the compiled functions by `kernel`.
_advance = compiled.advance_period
_root_loads = compiled.root_loads_packed
_observer_update = observer_kernel.update_into
_observer_work_size = observer_kernel.work_size
_torque = compiled_law._torque
_filter_step = velocity_filter.filter_step
_energy_balance = blowup.energy_balance
_KERNEL: dict[str, Any] = {}


def kernel() -> Any:
    """
    Return the compiled `_run_periods` (needs numba; compiles or loads the cache once).

    ``run(pconsts, pwork, x, held, command, plant_tau, monitor, pack, lgain, scale, x̂,
    previous, velocity, law, K_b, law_state, tip_row, dt, steps0, k0, count, stride, out_t,
    out_tm, out_joint, out_command, out_estimate, out_x, out_loads, status)``: the plant's
    packed constants and work buffer (`flexbeam_sim.model.compiled.PeriodKernel`), state x
    (in place), the held torque and the last command [N m] (in place), the torque of the last
    step (out), the monitor state; the observer's constants (`ObserverKernel`), x̂ and its
    last sample and velocity filter (in place); the law's constants and state
    (`flexbeam_controller.compiled_law`); φ_j(1); the period dt [s], the plant's step count,
    the index k0 of the last sample, the periods to run and the field stride; the output rows
    (one per sample) and status = [samples done, reason].
    """
    if not _KERNEL:
        from numba import njit

        global _advance, _root_loads, _observer_update, _observer_work_size, _torque
        global _filter_step, _energy_balance
        compiled.drop_stale_cache(__file__, *(str(module.__file__) for module in (
            compiled, observer_kernel, compiled_law, velocity_filter, blowup)))
        plant = compiled.compile_kernels()
        observer = observer_kernel.compile_kernels()
        _advance, _root_loads = plant['advance_period'], plant['root_loads_packed']
        _observer_update, _observer_work_size = observer['update_into'], observer['work_size']
        _torque = compiled_law.compiled_torque()
        velocity_filter._compiled_run()
        _filter_step = velocity_filter._step
        _energy_balance = njit(cache=True)(blowup.energy_balance)
        _KERNEL['run'] = njit(cache=True)(_run_periods)
    return _KERNEL['run']


def unsupported(plant: Plant, observer: Observer, controller: Controller) -> str | None:
    """
    Return why the kernel cannot run these objects, or None when it can.

    It needs the plant's compiled period with its monitor on the plant model's own energy
    (the kernel's E(x)), for every plant model (the floating-frame and stiffening terms too,
    e.g. ``model.preset:=physical`` with ``observer.model.preset:=paper``), the observer's
    compiled update (paper kinematics only) and a configuration of
    `flexbeam_controller.compiled_law.supports`.
    """
    if plant.integrator.kernel is None or observer._kernel is None:
        return 'the plant or the observer runs its numpy path'
    if (type(plant.blowup) is not blowup.BlowupMonitor
            or plant.blowup.energy_function != plant.model.energy):
        return "the plant's blow-up monitor is not the default one"
    if not compiled_law.supports(controller):
        return ('the controller configuration is not compiled (controller.gravity matched, '
                'controller.k3_filter_hz 0, or the damping variant on a heavy beam)')
    return None


class PeriodRunner:
    """
    The compiled periods of one plant, observer and controller, synced with the objects.

    Each `run` reads the objects' states, runs the kernel and writes the states back, so the
    Python path can take over (or have run) any period in between. The objects are those
    `unsupported` accepts; ``stride``: periods between two field samples
    (``recording.field_stride``); ``capacity``: most periods per `run`.
    """

    def __init__(self, plant: Plant, observer: Observer, controller: Controller, stride: int,
                 capacity: int) -> None:
        self._run = kernel()
        self.plant, self.observer, self.controller = plant, observer, controller
        self.stride = int(stride)
        self.capacity = int(capacity)
        period = plant.integrator.kernel
        assert period is not None
        self._pconsts, self._pwork = period.consts, period.work
        obs = observer._kernel
        assert obs is not None
        self._pack, self._lgain, self._scale = obs.pack, obs.lgain, obs.scale
        self._law, self._gain = compiled_law.law_constants(controller)
        self._tip_row = np.ascontiguousarray(plant._tip_row, dtype=np.float64)
        size = plant.model.n_state
        n = observer.model.n_dof
        self.t = np.zeros(capacity)
        self.tm = np.zeros(capacity)
        self.joint = np.zeros((capacity, 9))
        self.command = np.zeros((capacity, 3))
        self.estimate = np.zeros((capacity, 2 * n + n + 5))
        self.x = np.zeros((capacity, size))
        self.loads = np.zeros((capacity, 3))
        self._status = np.zeros(2, dtype=np.int64)
        self._monitor = np.zeros(MONITOR_SIZE)
        self._previous = np.zeros(PREVIOUS_SIZE)
        self._velocity = np.zeros(VELOCITY_SIZE)
        self._warm_up()

    def _warm_up(self) -> None:
        # A call of no period with arguments of `run`'s types: numba compiles (or loads from
        # its cache) the kernel for them now, at construction, not inside the first chunk.
        plant, osize = self.plant, 2 * self.observer.model.n_dof
        self._run(self._pconsts, self._pwork, plant._x.copy(), np.zeros(3), np.zeros(3),
                  np.zeros(3), np.zeros(MONITOR_SIZE), self._pack, self._lgain, self._scale,
                  np.zeros(osize), np.zeros(PREVIOUS_SIZE), np.zeros(VELOCITY_SIZE), self._law,
                  self._gain, compiled_law.law_state(self.controller), self._tip_row, plant.dt,
                  plant._steps, 0, 0, self.stride, self.t[0:], self.tm[0:], self.joint[0:],
                  self.command[0:], self.estimate[0:], self.x[0:], self.loads[0:],
                  np.zeros(2, dtype=np.int64))

    def run(self, k0: int, count: int, held: FloatArray, command: FloatArray,
            row: int = 0) -> tuple[int, int]:
        """
        Run up to ``count`` periods after the sample k0 (step, then sample k0 + 1, …).

        k0: the loop's k of the last sample (field samples at k % stride == 0); ``row + count``
        ≤ ``capacity``, ``row`` the output row of the first sample (earlier rows are kept);
        ``held`` (the torque over the next step) and ``command`` [N m] are updated in place.
        Returns the samples done (output rows) and why the call ended: `DONE`, `BEFORE_STEP`
        (the next step is the Python path's) or `BEFORE_SAMPLE` (the step after the last row
        is done, its sample is the Python path's).
        """
        plant, observer, controller = self.plant, self.observer, self.controller
        monitor, previous, velocity = self._monitor, self._previous, self._velocity
        energy = plant.blowup
        assert energy._e0 is not None
        monitor[:] = (energy._e0, energy._rtol, energy._atol, energy._every, energy._work,
                      energy._abs_work, energy._steps)
        assert observer._x is not None
        xhat = observer._x.copy()
        previous[0] = observer._t
        previous[1:4], previous[4:7], previous[7:10] = (observer._theta, observer._dtheta,
                                                        observer._tau)
        filt = observer._filter
        assert filt is not None
        velocity[:8] = filt._rows if filt._rows else np.nan
        velocity[8:11], velocity[11:14], velocity[14:17] = filt._y, filt._v, filt._position
        velocity[17] = filt._dt
        lstate = compiled_law.law_state(controller)
        plant_tau = np.array(plant.tau, dtype=np.float64)
        status = self._status
        steps0 = plant._steps
        if row + count > self.capacity:
            msg = f'{row} + {count} periods exceed the capacity {self.capacity}'
            raise ValueError(msg)
        self._run(self._pconsts, self._pwork, plant._x, held, command, plant_tau, monitor,
                  self._pack, self._lgain, self._scale, xhat, previous, velocity, self._law,
                  self._gain, lstate, self._tip_row, plant.dt, steps0, k0, count, self.stride,
                  self.t[row:], self.tm[row:], self.joint[row:], self.command[row:],
                  self.estimate[row:], self.x[row:], self.loads[row:], status)
        samples, reason = int(status[0]), int(status[1])
        stepped = samples + (reason == BEFORE_SAMPLE)
        # Plant.step's bookkeeping, the monitor's sums, the observer's and the law's states.
        if stepped:
            plant._steps = steps0 + stepped
            plant.t = plant._steps * plant.dt
            plant.tau = plant_tau
        energy._work, energy._abs_work, energy._steps = (float(monitor[4]), float(monitor[5]),
                                                         int(monitor[6]))
        if samples:
            observer._x = xhat
            observer._t = float(previous[0])
            observer._theta = previous[1:4].copy()
            observer._dtheta = previous[4:7].copy()
            observer._tau = previous[7:10].copy()
            filt._y = velocity[8:11].tolist()
            filt._v = velocity[11:14].tolist()
            filt._position = velocity[14:17].tolist()
            compiled_law.store_law_state(controller, lstate)
        return samples, reason

    def estimate_at(self, j: int) -> Estimate:
        """Return the observer's `Estimate` of output row j (as `Observer.update` gives it)."""
        model = self.observer.model
        n = model.n_dof
        size = 2 * n
        out = self.estimate[j].copy()
        return Estimate.from_trusted(
            t=float(self.tm[j]), theta=out[:3], dtheta=out[n:n + 3], q=out[3:n],
            dq=out[n + 3:size], ddtheta=out[size:size + 3], ddq=out[size + 3:size + n],
            root_moment=float(out[size + n]), root_shear=float(out[size + n + 1]),
            joint_load=out[size + n + 2:], velocity_estimated=False, model=model)
