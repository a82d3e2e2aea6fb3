"""Issue 7's peer simulators (Exudyn, MuJoCo) on our beam and arm, next to our plant.

Optional: needs ``exudyn`` and ``mujoco``, which the project does not depend on; install them
into a separate venv (``python3 -m venv /work/peers-venv && /work/peers-venv/bin/pip install
exudyn mujoco numpy scipy pyyaml numba && /work/peers-venv/bin/pip install -e . --no-deps``)
and run ``/work/peers-venv/bin/python benchmarks/peers.py``. Without them it prints why and
exits 0. Never imported by the tests or the package; not in CI.

The beam (l, EI, ρK) and the arm (L_i, L_ig, m_i, I_i) come from config/paper.yaml through
``ModelParams``; the clamp is rigid at the end P3 of link 3, along the link axis (model notes 1).

1. Clamped beam (arm locked, no gravity): the first three bending frequencies against the
   Euler–Bernoulli cantilever, f_n = β_n² √(EI/ρK) / (2π l²), β_n l = 1.8751, 4.6941, 7.8548.
   Each from the eigenvalues of the tool's linearised undamped system at the straight beam:

   * ours (``ArmBeamModel.clamped_frequencies``, N = 4, 8 modes);
   * Exudyn: ``ObjectANCFCable2D`` elements, root node's four coordinates fixed,
     ``mbs.ComputeODE2Eigenvalues`` (dense, constraints projected out). The cable is
     extensible: EA is that of a steel strip with our EI and ρK (E = 210 GPa, ρ = 7850 kg/m³,
     EA = E ρK / ρ = 1.34e7 N), whose first axial mode √(EA/ρK) / (4l) ≈ 1.3 kHz lies far
     above the bending modes compared (checked);
   * MuJoCo 4: a 1D ``flexcomp`` discrete elastic rod (the successor of 3.x's
     ``elasticity.cable`` plugin and ``composite`` cable, removed in 4.0), circular section
     with E = EI / I, the first edge pinned to link 3 (``<pin id="0 1"/>``) and placed half
     behind the clamp, the clamp offset MuJoCo's documentation recommends for cantilever
     bending (``doc/skills/deformables``: spacing h = l / (n − ½) for n edges). Lumped masses
     ρK h at the free vertices, ρK h / 2 at the tip (``mjModel.body_mass`` after compiling;
     flexcomp's own ``mass`` gives every vertex the same share, i.e. a tip twice too heavy:
     also printed). Frequencies from M (``mj_fullM``) and K (central differences of
     ``qfrc_passive``) over the in-plane transverse slide DOFs: the rod has no stretching
     stiffness (edge equality constraints keep it inextensible), and at the straight beam the
     axial and out-of-plane DOFs decouple from in-plane bending.

2. Arm + beam move, fixed step 1 ms, g = 0 (as ``benchmarks/plant.py``): from the paper's
   pose θ0 = (2.2, 1.7, 0.2) rad to (2.3, 1.8, 0.1) rad along a quintic in 2 s, then held, 5 s
   in all; joints driven by PD torques τ = k_p (θ_ref − θ) − k_d θ̇ (``PD_GAINS``). Ours:
   ``Plant.step`` (compiled RK4 period where numba is installed) with τ computed per period
   in Python and held, the paper model (config/paper.yaml) and, for the comparison, the
   floating-frame + geometric-stiffening model (numpy path). Exudyn: 2D rigid bodies with
   ``RevoluteJoint2D``, the cable clamped with a ``GenericJoint`` (x, y, rotation z), the PD as
   ``CoordinateSpringDamper`` on the relative angles with the offset set by a pre-step
   function, ``SolveDynamic`` with its implicit trapezoidal rule (Newmark β = ¼, γ = ½,
   index-2) and its generalized-α (spectral radius 0.9), fixed step (``adaptiveStep`` off),
   modified Newton, dense linear solver, Newton absolute tolerance 1e-6 (the default 1e-10 is
   below the round-off of the residual at this EA: the fixed-step run fails). MuJoCo: hinge
   joints, ``position`` actuators (k_p, k_v) with ctrl = θ_ref per step, ``mj_step``; MuJoCo's
   default integrator (semi-implicit Euler) and ``discrete`` (implicit in the rod's
   stiffness, what MuJoCo recommends for rods), edges ``<edge equality="true"
   solref="0.003 1"/>``; ``discrete`` also at 0.25 ms. RTF = simulated s / CPU s
   (``time.process_time`` of this process, which counts every thread; one BLAS thread,
   Exudyn's default one thread), the median of ``--repeat`` runs, set-up excluded. The
   accuracy of a run: its u(t, l) (tip deflection in the beam frame) every 10 ms against our
   N = 16 floating-frame + stiffening run, as max |u − u_ref| / max |u_ref|.

3. Rigid rotation: the free arm (τ = 0) spun at θ̇1(0) = 0.1 rad/s with the beam straight and
   turning with it; the mean u(t, l) over 0.2-1 s, ours and MuJoCo at 1 ms and 0.25 ms. It
   isolates a MuJoCo step-size error that section 2 shows: the rod bends against a clamp
   that turns, by ≈ 1.5 ω h l whatever the integrator and the edge count.

Run: ``python benchmarks/peers.py [--repeat 3] [--duration 5]``.
"""

from __future__ import annotations

import os

# One BLAS thread, as benchmarks/performance.py: single core.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
import importlib
import importlib.util
from pathlib import Path
import statistics
import sys
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.parameters import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant

FloatArray = NDArray[np.float64]

PAPER_YAML = Path(__file__).resolve().parents[1] / 'config' / 'paper.yaml'
#: β_n l of the clamped-free beam, modes 1-3.
BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382])
DT = 1e-3
THETA0 = np.array([2.2, 1.7, 0.2])
THETA1 = np.array([2.3, 1.8, 0.1])
MOVE_S = 2.0
#: (k_p [N m/rad], k_d [N m s/rad]) per joint.
PD_GAINS = ((2000.0, 200.0), (1000.0, 100.0), (300.0, 20.0))
#: Steel strip with our EI and ρK: E = 210 GPa, ρ = 7850 kg/m³, EA = E ρK / ρ [N].
STEEL_E, STEEL_RHO = 210e9, 7850.0
#: Radius of MuJoCo's circular rod section [m] (E = EI / (π r⁴/4); only I enters bending).
ROD_RADIUS = 0.004
EXUDYN_ELEMENTS = (2, 4, 8, 16)
MUJOCO_EDGES = (5, 10, 20, 40)
OUR_MODES = (4, 8)
#: u(t, l) is sampled every SAMPLE_STEPS steps (10 ms) for the comparison of the runs.
SAMPLE_STEPS = 10
#: Modes of the reference run (ours with the floating frame and geometric stiffening).
REFERENCE_MODES = 16
#: Initial θ̇1 of the rigid-rotation check [rad/s].
ROTATION_RATE = 0.1
#: MuJoCo's finer step for the runs that show its step-size error [s].
FINE_STEP = 2.5e-4
SKIP = 'skipped: pip install exudyn mujoco into a separate venv (see the docstring)'


def peer(name: str) -> Any:
    """Import a peer's (untyped, optional) module."""
    return importlib.import_module(name)


@dataclass(frozen=True)
class Setup:
    """Our parameters (config/paper.yaml) and the move: the one input of every simulator."""

    params: ModelParams

    @property
    def kp(self) -> FloatArray:
        """Proportional gains k_p [N m/rad]."""
        return np.array([g[0] for g in PD_GAINS])

    @property
    def kd(self) -> FloatArray:
        """Derivative gains k_d [N m s/rad]."""
        return np.array([g[1] for g in PD_GAINS])

    @property
    def axial_stiffness(self) -> float:
        """EA of the steel strip with our ρK [N]."""
        return STEEL_E * self.params.linear_density / STEEL_RHO

    def analytical_hz(self) -> FloatArray:
        """Cantilever f_1..3 = β_n² √(EI/ρK) / (2π l²) [Hz]."""
        p = self.params
        hz: FloatArray = BETA_L**2 * np.sqrt(p.flexural_rigidity / p.linear_density) / (
            2 * np.pi * p.beam_length**2)
        return hz


def load_setup() -> Setup:
    """Read config/paper.yaml; g = 0 for the comparison (the beam weight is off there too)."""
    params = ModelParams.from_parameters(load_parameters(PAPER_YAML)).replace(gravity=0.0)
    return Setup(params)


def reference(t: float) -> FloatArray:
    """θ_ref(t): quintic from θ0 to θ1 over MOVE_S, zero velocity and acceleration at ends."""
    s = min(t / MOVE_S, 1.0)
    theta: FloatArray = THETA0 + (THETA1 - THETA0) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    return theta


def unit(angle: float) -> FloatArray:
    """e(a) = (cos a, sin a, 0)."""
    return np.array([np.cos(angle), np.sin(angle), 0.0])


def joint_points(p: ModelParams, theta: FloatArray) -> list[FloatArray]:
    """Joint 1, 2, 3 and the clamp P3 for relative angles θ (model notes 2)."""
    phi = np.cumsum(theta)
    points = [np.zeros(3)]
    for length, angle in zip(p.link_lengths, phi, strict=True):
        points.append(points[-1] + length * unit(angle))
    return points


def tip_deflection(p: ModelParams, theta: FloatArray, tip: FloatArray) -> float:
    """u(l) = (R(l) − P3) · n3 of a tip point in the plane [m]."""
    phi = float(np.sum(theta))
    normal = np.array([-np.sin(phi), np.cos(phi), 0.0])
    return float((tip - joint_points(p, theta)[3]) @ normal)


@dataclass(frozen=True)
class Run:
    """One timed fixed-step run of the move: CPU s, u(t_k, l) every SAMPLE_STEPS, θ3(end)."""

    cpu_s: float
    duration_s: float
    tip: FloatArray
    theta3_end: float

    @property
    def rtf(self) -> float:
        """Simulated s per CPU s."""
        return self.duration_s / self.cpu_s


def median_run(make: Callable[[], Run], repeat: int) -> tuple[Run, float]:
    """Return the first run and the median RTF of ``repeat`` runs."""
    runs = [make() for _ in range(repeat)]
    return runs[0], statistics.median(r.rtf for r in runs)


# --- ours ----------------------------------------------------------------------------------

def ours_clamped(setup: Setup, modes: int) -> FloatArray:
    """Clamped f_1..3 of our Galerkin model at N modes [Hz] (eigenvalues, model notes 5)."""
    model = ArmBeamModel(setup.params.replace(modes=modes))
    return model.clamped_frequencies(THETA0)[:3] / (2 * np.pi)


def ours_move(setup: Setup, modes: int, duration: float, full_model: bool = False) -> Run:
    """
    Our plant on the move, PD torque computed per period and held (ZOH).

    ``full_model`` switches on the floating-frame axial velocity and the geometric stiffening
    (model notes 12), which the peers' nonlinear beams contain, for the comparison of u(t, l).
    """
    params = setup.params.replace(modes=modes)
    if full_model:
        params = params.replace(floating_frame=True, geometric_stiffening=True)
    model = ArmBeamModel(params)
    plant = Plant(model, rate_hz=1.0 / DT, theta0=THETA0)
    n = model.n_modes
    kp, kd = setup.kp, setup.kd
    steps = round(duration / DT)
    tip = np.zeros(steps // SAMPLE_STEPS)
    start = time.process_time()
    for k in range(steps):
        x = plant.state
        plant.step(kp * (reference(k * DT) - x[:3]) - kd * x[3 + n:6 + n])
        if (k + 1) % SAMPLE_STEPS == 0:
            tip[(k + 1) // SAMPLE_STEPS - 1] = plant.tip_deflection()
    spent = time.process_time() - start
    return Run(spent, duration, tip, float(plant.state[2]))


# --- Exudyn --------------------------------------------------------------------------------

def exudyn_cable(setup: Setup) -> Any:
    """ObjectANCFCable2D template with our ρK, EI and the steel strip's EA."""
    p = setup.params
    return peer('exudyn.itemInterface').ObjectANCFCable2D(
        massPerLength=p.linear_density, bendingStiffness=p.flexural_rigidity,
        axialStiffness=setup.axial_stiffness)


def exudyn_clamped(setup: Setup, elements: int) -> FloatArray:
    """Clamped f_1..3 of ``elements`` ANCF cable elements [Hz] (ComputeODE2Eigenvalues)."""
    container = peer('exudyn').SystemContainer()
    mbs = container.AddSystem()
    peer('exudyn.beams').GenerateBeamElementsAlongLine(
        mbs, [0.0, 0.0, 0.0], [setup.params.beam_length, 0.0, 0.0], elements,
        exudyn_cable(setup), groundConstraintsStart=[1, 1, 1, 1])
    mbs.Assemble()
    hz, _ = mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)
    first_axial = np.sqrt(setup.axial_stiffness / setup.params.linear_density) / (
        4 * setup.params.beam_length)
    if not hz[2] < 0.5 * first_axial:
        msg = f'Exudyn: f3 = {hz[2]:.1f} Hz is not clear of the axial modes ({first_axial:.0f})'
        raise RuntimeError(msg)
    return np.asarray(hz[:3])


def exudyn_move(setup: Setup, elements: int, duration: float,
                solver: str = 'TrapezoidalIndex2') -> Run:
    """
    Exudyn arm + ANCF beam on the move, fixed 1 ms step.

    ``solver`` is an ``exudyn.DynamicSolverType``: 'TrapezoidalIndex2' (Newmark β = ¼,
    γ = ½, index-2 constraints) or 'GeneralizedAlpha' (its default spectral radius 0.9).
    """
    exudyn = peer('exudyn')
    ei = peer('exudyn.itemInterface')
    p = setup.params
    container = exudyn.SystemContainer()
    mbs = container.AddSystem()
    ground = mbs.AddObject(ei.ObjectGround())
    ground_angle = mbs.AddMarker(ei.MarkerNodeCoordinate(
        nodeNumber=mbs.AddNode(ei.NodePointGround()), coordinate=0))
    phi = np.cumsum(THETA0)
    points = joint_points(p, THETA0)
    pd_objects: list[Any] = []
    nodes: list[Any] = []
    bodies: list[Any] = []
    for i in range(3):
        com = points[i] + p.com_distances[i] * unit(phi[i])
        node = mbs.AddNode(ei.NodeRigidBody2D(referenceCoordinates=[com[0], com[1], phi[i]]))
        body = mbs.AddObject(ei.ObjectRigidBody2D(mass=p.masses[i], inertia=p.inertias[i],
                                                  nodeNumber=node))
        proximal = mbs.AddMarker(ei.MarkerBodyPosition(
            bodyNumber=body, localPosition=[-p.com_distances[i], 0.0, 0.0]))
        if i == 0:
            parent = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=ground,
                                                         localPosition=[0.0, 0.0, 0.0]))
            parent_angle = ground_angle
        else:
            parent = mbs.AddMarker(ei.MarkerBodyPosition(
                bodyNumber=bodies[-1],
                localPosition=[p.link_lengths[i - 1] - p.com_distances[i - 1], 0.0, 0.0]))
            parent_angle = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=nodes[-1],
                                                                 coordinate=2))
        mbs.AddObject(ei.RevoluteJoint2D(markerNumbers=[parent, proximal]))
        angle = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=2))
        # The node's coordinate is φ_i − φ_i(0): the relative one is θ_i − θ_i(0).
        pd_objects.append(mbs.AddObject(ei.CoordinateSpringDamper(
            markerNumbers=[parent_angle, angle], stiffness=setup.kp[i],
            damping=setup.kd[i], offset=0.0)))
        nodes.append(node)
        bodies.append(body)
    beam = peer('exudyn.beams').GenerateBeamElementsAlongLine(
        mbs, list(points[3]), list(points[3] + p.beam_length * unit(phi[2])), elements,
        exudyn_cable(setup))
    clamp_beam = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=beam['elements'][0],
                                                  localPosition=[0.0, 0.0, 0.0]))
    clamp_arm = mbs.AddMarker(ei.MarkerBodyRigid(
        bodyNumber=bodies[2], localPosition=[p.link_lengths[2] - p.com_distances[2], 0.0, 0.0]))
    mbs.AddObject(ei.GenericJoint(markerNumbers=[clamp_arm, clamp_beam],
                                  constrainedAxes=[1, 1, 0, 0, 0, 1]))
    tip_node = beam['nodes'][-1]
    steps = round(duration / DT)
    tip = np.full(steps // SAMPLE_STEPS, np.nan)

    def theta_now() -> FloatArray:
        phi_now = [mbs.GetNodeOutput(n, exudyn.OutputVariableType.Coordinates)[2] for n in nodes]
        return np.diff(np.concatenate(([0.0], phi + np.array(phi_now))))

    def pre_step(mbs_: Any, t: float) -> bool:
        # Exudyn passes the end time t of the step about to be solved; the state is at t − DT.
        # The offset is θ_ref at the step's start, held over it as ours and MuJoCo hold theirs.
        k = round(t / DT) - 1
        offsets = reference(k * DT) - THETA0
        for obj, offset in zip(pd_objects, offsets, strict=True):
            mbs_.SetObjectParameter(obj, 'offset', float(offset))
        if k and k % SAMPLE_STEPS == 0:
            tip[k // SAMPLE_STEPS - 1] = sample()
        return True

    def sample() -> float:
        position = mbs.GetNodeOutput(tip_node, exudyn.OutputVariableType.Position)
        return tip_deflection(p, theta_now(), np.asarray(position))

    mbs.SetPreStepUserFunction(pre_step)
    mbs.Assemble()
    settings = exudyn.SimulationSettings()
    integration = settings.timeIntegration
    integration.endTime = duration
    integration.numberOfSteps = steps
    integration.adaptiveStep = False
    integration.verboseMode = 0
    integration.newton.useModifiedNewton = True
    integration.newton.absoluteTolerance = 1e-6
    settings.parallel.numberOfThreads = 1
    settings.solution.file.write = False
    settings.show.computationTime = False
    settings.linearSolver.solverType = exudyn.LinearSolverType.EXUdense
    start = time.process_time()
    mbs.SolveDynamic(settings, solverType=getattr(exudyn.DynamicSolverType, solver))
    spent = time.process_time() - start
    tip[-1] = sample()
    return Run(spent, duration, tip, float(theta_now()[2]))


# --- MuJoCo --------------------------------------------------------------------------------

def mujoco_xml(setup: Setup, edges: int, integrator: str) -> str:
    """MJCF of the arm (at θ0 in qpos0) holding an ``edges``-edge elastic rod, clamped."""
    p = setup.params
    h = p.beam_length / (edges - 0.5)
    vertices = edges + 1
    first = p.link_lengths[2] - 0.5 * h  # half the pinned edge behind the clamp
    second_moment = np.pi * ROD_RADIUS**4 / 4
    rod = (
        f'<flexcomp name="rod" type="grid" dim="1" count="{vertices} 1 1" spacing="{h!r} 1 1" '
        f'pos="{first + 0.5 * (vertices - 1) * h!r} 0 0" radius="{ROD_RADIUS}" '
        f'mass="{p.linear_density * h * vertices!r}"><pin id="0 1"/>'
        '<edge equality="true" solref="0.003 1" solimp="0.99 0.999 0.001"/>'
        f'<elasticity young="{p.flexural_rigidity / second_moment!r}" section="circle"/>'
        '<contact contype="0" conaffinity="0"/></flexcomp>')
    inner = rod
    for i in (2, 1, 0):
        inertia = p.inertias[i]
        pos = 0.0 if i == 0 else p.link_lengths[i - 1]
        angle = float(THETA0[i])
        inner = (f'<body name="link{i + 1}" pos="{pos!r} 0 0" axisangle="0 0 1 {angle!r}">'
                 f'<joint name="j{i + 1}" type="hinge" axis="0 0 1"/>'
                 f'<inertial pos="{p.com_distances[i]!r} 0 0" mass="{p.masses[i]!r}" '
                 f'diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>{inner}</body>')
    actuators = ''.join(f'<position joint="j{i + 1}" kp="{kp!r}" kv="{kd!r}"/>'
                        for i, (kp, kd) in enumerate(PD_GAINS))
    return (f'<mujoco><compiler angle="radian"/><option timestep="{DT!r}" gravity="0 0 0" '
            f'integrator="{integrator}"/><worldbody>{inner}</worldbody>'
            f'<actuator>{actuators}</actuator></mujoco>')


def mujoco_model(setup: Setup, edges: int, integrator: str, lumped: bool = True) -> Any:
    """Compiled model and the rod's vertex bodies; lumped masses ρK h, tip ρK h / 2."""
    mujoco = peer('mujoco')
    model = mujoco.MjModel.from_xml_string(mujoco_xml(setup, edges, integrator))
    vertices = [b for b in range(model.nbody)
                if model.body(b).name.startswith('rod_') and 'twist' not in model.body(b).name]
    if lumped:
        h = setup.params.beam_length / (edges - 0.5)
        model.body_mass[vertices] = setup.params.linear_density * h
        model.body_mass[vertices[-1]] = 0.5 * setup.params.linear_density * h
    return model, vertices


def mujoco_clamped(setup: Setup, edges: int, lumped: bool = True) -> FloatArray:
    """Clamped f_1..3 of the rod [Hz]: M and ∂qfrc_passive/∂q over the in-plane slides."""
    mujoco = peer('mujoco')
    model, vertices = mujoco_model(setup, edges, 'Euler', lumped)
    dofs = [int(model.jnt_dofadr[j]) for j in range(model.njnt)
            if model.jnt_bodyid[j] in vertices and abs(model.jnt_axis[j][1]) > 0.5]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    stiffness = np.zeros((len(dofs), len(dofs)))
    step = 1e-7
    for k, dof in enumerate(dofs):  # slides: qpos address = dof address
        for sign in (1.0, -1.0):
            data.qpos[:] = model.qpos0
            data.qpos[dof] += sign * step
            mujoco.mj_forward(model, data)
            stiffness[:, k] -= sign * data.qfrc_passive[dofs] / (2 * step)
    omega2 = np.linalg.eigvals(np.linalg.solve(mass[np.ix_(dofs, dofs)], stiffness)).real
    hz: FloatArray = np.sqrt(np.sort(omega2)[:3]) / (2 * np.pi)
    return hz


def mujoco_unstable(data: Any) -> bool:
    """Whether MuJoCo flagged a non-finite or huge state (it then resets the state and warns)."""
    warning = peer('mujoco').mjtWarning
    return any(data.warning[w].number > 0 for w in
               (warning.mjWARN_BADQPOS, warning.mjWARN_BADQVEL, warning.mjWARN_BADQACC))


def mujoco_move(setup: Setup, edges: int, integrator: str, duration: float,
                timestep: float = DT) -> Run:
    """MuJoCo arm + rod on the move, ctrl = θ_ref − θ0 per step, ``mj_step``."""
    mujoco = peer('mujoco')
    model, vertices = mujoco_model(setup, edges, integrator)
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    steps = round(duration / timestep)
    every = round(SAMPLE_STEPS * DT / timestep)
    tip = np.zeros(steps // every)
    start = time.process_time()
    for k in range(steps):
        data.ctrl[:] = reference(k * timestep) - THETA0
        mujoco.mj_step(model, data)
        if (k + 1) % every == 0:
            tip[(k + 1) // every - 1] = tip_deflection(
                setup.params, THETA0 + data.qpos[:3], np.array(data.xpos[vertices[-1]]))
    spent = time.process_time() - start
    if mujoco_unstable(data):
        tip[:] = np.nan
    return Run(spent, duration, tip, float(THETA0[2] + data.qpos[2]))


def mujoco_rotation(setup: Setup, edges: int, integrator: str, timestep: float) -> float:
    """Mean u(t, l) [m] over 0.2-1 s of the free arm spun at θ̇1(0) = ROTATION_RATE, τ = 0."""
    mujoco = peer('mujoco')
    model, vertices = mujoco_model(setup, edges, integrator)
    model.opt.timestep = timestep
    model.actuator_gainprm[:] = 0.0  # no actuator force: the arm turns freely
    model.actuator_biasprm[:] = 0.0
    data = mujoco.MjData(model)
    data.qvel[0] = ROTATION_RATE  # the rod's slides are in link 3's frame: it turns rigidly
    samples = []
    for k in range(round(1.0 / timestep)):
        mujoco.mj_step(model, data)
        if (k + 1) * timestep >= 0.2:
            samples.append(tip_deflection(setup.params, THETA0 + data.qpos[:3],
                                          np.array(data.xpos[vertices[-1]])))
    return float('nan') if mujoco_unstable(data) else float(np.mean(samples))


def ours_rotation(setup: Setup, modes: int, full_model: bool) -> float:
    """Mean u(t, l) [m] over 0.2-1 s of our free arm spun at θ̇1(0) = ROTATION_RATE, τ = 0."""
    params = setup.params.replace(modes=modes)
    if full_model:
        params = params.replace(floating_frame=True, geometric_stiffening=True)
    plant = Plant(ArmBeamModel(params), rate_hz=1.0 / DT, theta0=THETA0,
                  dtheta0=(ROTATION_RATE, 0.0, 0.0))
    samples = []
    zero = np.zeros(3)
    for k in range(round(1.0 / DT)):
        plant.step(zero)
        if (k + 1) * DT >= 0.2:
            samples.append(plant.tip_deflection())
    return float(np.mean(samples))


# --- report --------------------------------------------------------------------------------

def errors(hz: FloatArray, analytical: FloatArray) -> str:
    """Relative errors of f_1..3 in %."""
    return ' '.join(f'{100 * (f / a - 1):+9.2e}' for f, a in zip(hz, analytical, strict=True))


def frequency_table(setup: Setup) -> None:
    analytical = setup.analytical_hz()
    print('1. clamped beam, arm locked, no gravity: f1-3 and errors vs the analytical cantilever '
          f"({', '.join(f'{f:.4f}' for f in analytical)} Hz); eigenvalues of each linearised "
          'system (exact for the discretisation, no time-step error)')
    print(f"{'simulator':<34} {'elements':>8} {'f1 [Hz]':>9} {'f2 [Hz]':>9} {'f3 [Hz]':>9} "
          f"{'err1 %':>9} {'err2 %':>9} {'err3 %':>9}")
    rows: list[tuple[str, int, FloatArray]] = [
        ('ours (Galerkin, clamped modes)', n, ours_clamped(setup, n)) for n in OUR_MODES]
    rows += [('Exudyn ANCFCable2D', n, exudyn_clamped(setup, n)) for n in EXUDYN_ELEMENTS]
    rows += [('MuJoCo flexcomp rod, lumped mass', n, mujoco_clamped(setup, n))
             for n in MUJOCO_EDGES]
    rows += [('MuJoCo flexcomp rod, flexcomp mass', n, mujoco_clamped(setup, n, lumped=False))
             for n in MUJOCO_EDGES]
    for name, n, hz in rows:
        print(f"{name:<34} {n:>8d} {' '.join(f'{f:9.4f}' for f in hz)} {errors(hz, analytical)}")


def move_table(setup: Setup, duration: float, repeat: int) -> None:
    reference_run = ours_move(setup, REFERENCE_MODES, duration, full_model=True)
    u_ref = reference_run.tip
    scale = float(np.abs(u_ref).max())
    print(f'\n2. arm + beam move, fixed step {DT * 1e3:g} ms, {duration:g} s, g = 0, PD to a '
          f'quintic from {THETA0.tolist()} to {THETA1.tolist()} rad in {MOVE_S:g} s; '
          f'CPU time, median RTF of {repeat}. Reference u(t, l): ours, N = {REFERENCE_MODES}, '
          f'floating frame + geometric stiffening (max |u| {1e3 * scale:.4f} mm); '
          'dev = max over t_k = 10 ms, 20 ms, ... of |u - u_ref| / max |u_ref|')
    print(f"{'simulator':<34} {'elements':>8} {'RTF':>8} {'CPU s':>8} {'max|u| [mm]':>12} "
          f"{'dev %':>8} {'theta3(end)':>12}")
    # (name, elements, run, repeats): ours with the full model runs on the numpy path (no
    # compiled kernel for those terms), 0.5-2x real time: timed once.
    cases: list[tuple[str, int, Callable[[], Run], int]] = [
        ('ours (RK4, compiled if numba)', n, partial(ours_move, setup, n, duration), repeat)
        for n in OUR_MODES]
    cases += [('ours, floating frame + stiffening', n,
               partial(ours_move, setup, n, duration, full_model=True), 1)
              for n in OUR_MODES]
    exudyn_solvers = (('TrapezoidalIndex2', 'trapezoidal'), ('GeneralizedAlpha', 'gen.-alpha'))
    for solver, label in exudyn_solvers:
        cases += [(f'Exudyn ANCF, {label}', n,
                   partial(exudyn_move, setup, n, duration, solver), repeat)
                  for n in EXUDYN_ELEMENTS]
    for integrator in ('Euler', 'discrete'):
        cases += [(f'MuJoCo rod, {integrator}', n,
                   partial(mujoco_move, setup, n, integrator, duration), repeat)
                  for n in MUJOCO_EDGES]
    cases += [(f'MuJoCo rod, discrete, {FINE_STEP * 1e3:g} ms', n,
               partial(mujoco_move, setup, n, 'discrete', duration, FINE_STEP), repeat)
              for n in (10, 20)]
    for name, n, make, repeats in cases:
        try:
            first, rtf = median_run(make, repeats)
        except Exception as error:  # a peer's solver failure is a result, not a crash
            print(f'{name:<34} {n:>8d} failed: {type(error).__name__}: {error}')
            continue
        deviation = float(np.abs(first.tip - u_ref).max()) / scale
        print(f'{name:<34} {n:>8d} {rtf:>8.1f} {first.cpu_s:>8.3f} '
              f'{1e3 * np.abs(first.tip).max():>12.4f} {100 * deviation:>8.2f} '
              f'{first.theta3_end:>12.6f}')


def rotation_table(setup: Setup) -> None:
    print(f'\n3. rigid rotation: arm free (tau = 0, no PD), theta1_dot(0) = {ROTATION_RATE:g} '
          'rad/s, beam undeformed and turning with it; mean u(t, l) over 0.2-1 s (a beam '
          'turning at constant rate stays nearly straight: only the small Coriolis and '
          'centrifugal terms bend it)')
    rows = [(f'ours, N = 8{label}', DT, partial(ours_rotation, setup, 8, full))
            for full, label in ((False, ''), (True, ', floating frame + stiffening'))]
    rows += [(f'MuJoCo rod, {integrator}, {n} edges', step,
              partial(mujoco_rotation, setup, n, integrator, step))
             for integrator, n in (('discrete', 10), ('discrete', 20), ('Euler', 5))
             for step in (DT, FINE_STEP)]
    print(f"{'simulator':<48} {'step [ms]':>9} {'mean u(l) [mm]':>15}")
    for name, step, run in rows:
        print(f'{name:<48} {step * 1e3:>9g} {1e3 * run():>15.4f}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--duration', type=float, default=5.0, help='simulated s of a move')
    parser.add_argument('--repeat', type=int, default=3, help='timed runs per case')
    args = parser.parse_args()
    missing = [name for name in ('exudyn', 'mujoco') if importlib.util.find_spec(name) is None]
    if missing:
        print(f"{SKIP} (missing: {', '.join(missing)})")
        sys.exit(0)
    print(f"exudyn {peer('exudyn').__version__}, mujoco {peer('mujoco').__version__}, "
          f'numpy {np.__version__}')
    setup = load_setup()
    frequency_table(setup)
    move_table(setup, args.duration, args.repeat)
    rotation_table(setup)


if __name__ == '__main__':
    main()
