"""Issue 7's peer simulators (Exudyn, MuJoCo, Drake, PyBullet) on our beam and arm, with ours.

Optional: needs ``exudyn``, ``mujoco``, ``drake`` and ``pybullet``, which the project does not
depend on; install them into a separate venv (``python3 -m venv /work/peers-venv &&
/work/peers-venv/bin/pip install exudyn mujoco drake pybullet numpy scipy pyyaml numba &&
/work/peers-venv/bin/pip install -e . --no-deps``) and run ``/work/peers-venv/bin/python
benchmarks/peers.py``. A peer that is not installed is skipped with a line saying so; with
none it exits 0. Never imported by the tests or the package; not in CI.

Drake and PyBullet have no beam element: there the beam is a chain of n rigid segments
joined by revolute joints with rotational springs (``Chain``), in the rigid finite element
method's division: n elements of h = l/n, each element's flexibility lumped at its middle as
a spring EI/h, so the joints sit at (k − ½) h; the half element at the root is rigid on link
3, the tip segment is h/2 long; segments carry ρK × length and the centroidal inertia
ρK length³/12. Chosen because it converges as h² (f1-3 from above); the chain with its first
joint at the clamp (n segments of h) converges as h, from below (section 1 prints both).

The beam (l, EI, ρK) and the arm (L_i, L_ig, m_i, I_i) come from paper.yaml through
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
   * Drake: the chain block of the ``MultibodyPlant``'s ``CalcMassMatrix`` at θ0 (arm
     locked) and K by central differences of the ``RevoluteSpring`` generalized forces;
   * PyBullet: the chain block of ``calculateMassMatrix`` and K = EI/h I, exact: PyBullet has
     no joint springs, the moves apply the spring torques themselves;
   * the chain's M from its geometry alone (``chain_mass_numpy``), a check of both tools'
     mass matrices, also for the variant with the first joint at the clamp.

2. Arm + beam move, fixed step 1 ms, g = 0 (as ``benchmarks/plant.py``): from the paper's
   pose θ0 = (2.2, 1.7, 0.2) rad to (2.3, 1.8, 0.1) rad along a quintic in 2 s, then held, 5 s
   in all; joints driven by PD torques τ = k_p (θ_ref − θ) − k_d θ̇ (``PD_GAINS``). Ours:
   ``Plant.step`` (compiled RK4 period where numba is installed) with τ computed per period
   in Python and held, the paper model (paper.yaml) and, for the comparison, the
   floating-frame + geometric-stiffening model (compiled too). Exudyn: 2D rigid bodies with
   ``RevoluteJoint2D``, the cable clamped with a ``GenericJoint`` (x, y, rotation z), the PD as
   ``CoordinateSpringDamper`` on the relative angles with the offset set by a pre-step
   function, ``SolveDynamic`` with its implicit trapezoidal rule (Newmark β = ¼, γ = ½,
   index-2) and its generalized-α (spectral radius 0.9), fixed step (``adaptiveStep`` off),
   modified Newton, dense linear solver, Newton absolute tolerance 1e-6 (the default 1e-10 is
   below the round-off of the residual at this EA: the fixed-step run fails). MuJoCo: hinge
   joints, ``position`` actuators (k_p, k_v) with ctrl = θ_ref per step, ``mj_step``; MuJoCo's
   default integrator (semi-implicit Euler) and ``discrete`` (implicit in the rod's
   stiffness, what MuJoCo recommends for rods), edges ``<edge equality="true"
   solref="0.003 1"/>``; ``discrete`` also at 0.25 ms.
   Drake: the chain's ``MultibodyPlant`` with the PD torque into its actuation input port
   (``FixValue``) and ``Simulator.AdvanceTo`` per step; continuous time with RK3, Radau3 or
   implicit Euler in fixed-step mode at 1 ms, or discrete (time_step = 1 ms) with TAMSI or
   SAP, whose force elements (the ``RevoluteSpring``) are explicit; SAP also with each
   spring as a PD-controlled actuator (gains EI/h, 0 about q_d = 0), which SAP solves
   implicitly. PyBullet: DIRECT, a URDF written to a temp dir, velocity motors off, link
   damping off, PD and spring torques by ``TORQUE_CONTROL`` before each ``stepSimulation``
   (semi-implicit Euler, explicit in the torques: stable for ω_max Δt < 2, ω_max the chain's
   highest frequency), at 1 ms and at the sub-step that keeps ω_max Δt ≤ 1.8 (PD held per
   1 ms, springs per sub-step). RTF = simulated s / CPU s
   (``time.process_time`` of this process, which counts every thread; one BLAS thread,
   Exudyn's default one thread), the median of ``--repeat`` runs, set-up excluded. The
   accuracy of a run: its u(t, l) (tip deflection in the beam frame) every 10 ms against our
   N = 16 floating-frame + stiffening run, as max |u − u_ref| / max |u_ref|.

3. Rigid rotation: the free arm (τ = 0) spun at θ̇1(0) = 0.1 rad/s with the beam straight and
   turning with it; the mean u(t, l) over 0.2-1 s, ours and MuJoCo at 1 ms and 0.25 ms. It
   isolates a MuJoCo step-size error that section 2 shows: the rod bends against a clamp
   that turns, by ≈ 1.5 ω h l whatever the integrator and the edge count.

Run: ``python benchmarks/peers.py [--repeat 3] [--duration 5] [--peers exudyn,mujoco,pydrake,
pybullet] [--sections 1,2,3]`` (peers by module name; ours always runs).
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
import importlib.metadata
import importlib.util
from pathlib import Path
import statistics
import sys
import tempfile
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.params.files import preset_params_file
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.plant import Plant

FloatArray = NDArray[np.float64]

PAPER_YAML = preset_params_file('paper')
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
#: Segments of the Drake and PyBullet chains: clamped frequencies and moves.
CHAIN_SEGMENTS = (5, 10, 11, 12, 20, 40, 80)
CHAIN_MOVES = (5, 12, 20)
#: ω_max Δt the sub-stepped PyBullet runs keep (semi-implicit Euler is stable below 2).
STABLE_RATE_STEP = 1.8
#: Peers: module name and distribution name.
PEERS = {'exudyn': 'exudyn', 'mujoco': 'mujoco', 'pydrake': 'drake', 'pybullet': 'pybullet'}
SKIP = ('skipped a peer: pip install exudyn mujoco drake pybullet into a separate venv '
        '(see the docstring)')


def peer(name: str) -> Any:
    """Import a peer's (untyped, optional) module."""
    return importlib.import_module(name)


@dataclass(frozen=True)
class Setup:
    """Our parameters (paper.yaml) and the move: the one input of every simulator."""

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
    """Read paper.yaml; g = 0 for the comparison (the beam weight is off there too)."""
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


# --- chains of rigid segments (Drake, PyBullet) --------------------------------------------

@dataclass(frozen=True)
class Chain:
    """
    The beam as n rigid segments joined by revolute joints with rotational springs EI/h.

    ``half`` (the rigid finite element method's division, default): the flexibility of each
    of the n elements of length h = l/n is lumped at its middle, so the joints sit at
    (k − ½) h, k = 1..n; the half element [0, h/2] is rigid on link 3 and the tip segment is
    h/2 long. Its frequencies converge as h² (from above). Without ``half``: joints at
    (k − 1) h, n segments of length h, the first joint at the clamp; its root spring EI/h
    lumps the curvature of [0, h] at x = 0, a first-order error (from below).
    Segments: mass ρK × length, centroidal inertia ρK length³ / 12.
    """

    n: int
    half: bool = True

    def step(self, length: float) -> float:
        """Element length h = l / n [m]."""
        return length / self.n

    def joints(self, length: float) -> FloatArray:
        """Joint positions x_k along the beam from the clamp [m]."""
        h = self.step(length)
        offset = 0.5 if self.half else 0.0
        joints: FloatArray = (np.arange(self.n) + offset) * h
        return joints

    def segments(self, length: float) -> FloatArray:
        """Lengths of the n moving segments, root to tip [m]."""
        segments: FloatArray = np.diff(np.append(self.joints(length), length))
        return segments

    def stiffness(self, p: ModelParams) -> float:
        """Rotational stiffness EI/h of every joint [N m/rad]."""
        return p.flexural_rigidity / self.step(p.beam_length)


def clamped_link(p: ModelParams, chain: Chain) -> tuple[float, float, float]:
    """
    Link 3 with the rigid root piece [0, x_1] of the beam on it.

    Returns its mass [kg], centre of mass from joint 3 [m] and centroidal inertia [kg m²]
    (parallel-axis sums of m3, L3g, I3 and the piece ρK x_1 at L3 + x_1 / 2).
    """
    piece = float(chain.joints(p.beam_length)[0])
    m3, c3, i3 = p.masses[2], p.com_distances[2], p.inertias[2]
    m_piece, c_piece = p.linear_density * piece, p.link_lengths[2] + 0.5 * piece
    mass = m3 + m_piece
    com = (m3 * c3 + m_piece * c_piece) / mass
    inertia = (i3 + m3 * (c3 - com)**2 + m_piece * piece**2 / 12
               + m_piece * (c_piece - com)**2)
    return mass, com, inertia


@dataclass(frozen=True)
class ChainBody:
    """One rigid body of the arm + chain: joint at ``joint`` [m] along its parent's axis."""

    name: str
    joint: float
    mass: float
    com: float
    inertia: float


def chain_bodies(p: ModelParams, chain: Chain) -> list[ChainBody]:
    """Links 1-3 (link 3 with the rigid root piece) and the n segments, parent to child."""
    mass3, com3, inertia3 = clamped_link(p, chain)
    bodies = [ChainBody(f'link{i + 1}', 0.0 if i == 0 else p.link_lengths[i - 1],
                        p.masses[i], p.com_distances[i], p.inertias[i]) for i in range(2)]
    bodies.append(ChainBody('link3', p.link_lengths[1], mass3, com3, inertia3))
    parent_end = p.link_lengths[2] + float(chain.joints(p.beam_length)[0])
    for k, length in enumerate(chain.segments(p.beam_length)):
        mass = p.linear_density * float(length)
        bodies.append(ChainBody(f'segment{k + 1}', parent_end, mass, 0.5 * float(length),
                                mass * float(length)**2 / 12))
        parent_end = float(length)
    return bodies


def chain_mass_numpy(p: ModelParams, chain: Chain) -> FloatArray:
    """
    M of the clamped chain's joint angles at the straight beam, from its geometry alone.

    Turning joint j by δ_j moves a point at x > x_j by (x − x_j) δ_j across the beam and turns
    the bodies beyond it by δ_j: M_jk = Σ over bodies b beyond j and k of
    m_b (c_b − x_j)(c_b − x_k) + I_b, c_b the body's centre of mass.
    """
    joints = chain.joints(p.beam_length)
    segments = chain.segments(p.beam_length)
    mass = np.zeros((chain.n, chain.n))
    for b, length in enumerate(segments):
        m_b = p.linear_density * length
        arm = joints[b] + 0.5 * length - joints[:b + 1]
        mass[:b + 1, :b + 1] += m_b * np.outer(arm, arm) + m_b * length**2 / 12
    return mass


def chain_hz(mass: FloatArray, stiffness: FloatArray) -> FloatArray:
    """f_1..3 [Hz] of M q̈ + K q = 0."""
    omega2 = np.sort(np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real)
    hz: FloatArray = np.sqrt(omega2[:3]) / (2 * np.pi)
    return hz


def chain_numpy_clamped(setup: Setup, chain: Chain) -> FloatArray:
    """Clamped f_1..3 of the chain [Hz] from ``chain_mass_numpy`` and K = EI/h I."""
    p = setup.params
    return chain_hz(chain_mass_numpy(p, chain), chain.stiffness(p) * np.eye(chain.n))


def chain_highest_rate(setup: Setup, chain: Chain) -> float:
    """Highest clamped chain frequency ω_max [rad/s]: explicit steps need ω_max Δt < 2 or less."""
    p = setup.params
    omega2 = np.linalg.eigvals(np.linalg.solve(chain_mass_numpy(p, chain),
                                               chain.stiffness(p) * np.eye(chain.n))).real
    return float(np.sqrt(omega2.max()))


# Drake

def drake_plant(setup: Setup, chain: Chain, time_step: float = 0.0,
                approximation: str = 'kSap', pd_springs: bool = False) -> tuple[Any, Any, Any]:
    """
    MultibodyPlant of the arm + chain, g = 0 (returns plant, context at θ0, tip body).

    Revolute joints about z, actuators on joints 1-3, ``RevoluteSpring`` EI/h at the chain's
    joints. ``time_step`` 0 is a continuous-time plant; otherwise discrete with the contact
    approximation ``approximation`` (a ``DiscreteContactApproximation`` name: its solver).
    ``pd_springs`` (discrete only): each spring as an actuator with PD gains (EI/h, 0) about
    q_d = 0 instead, which SAP treats implicitly where it takes force elements explicitly.
    """
    pd = peer('pydrake.all')
    plant = pd.MultibodyPlant(time_step)
    if time_step:
        plant.set_discrete_contact_approximation(
            getattr(pd.DiscreteContactApproximation, approximation))
    parent = plant.world_body()
    body = parent
    z = np.array([0.0, 0.0, 1.0])
    k_spring = chain.stiffness(setup.params)
    for i, spec in enumerate(chain_bodies(setup.params, chain)):
        inertia = pd.RotationalInertia(spec.inertia, spec.inertia, spec.inertia)
        body = plant.AddRigidBody(spec.name, pd.SpatialInertia.MakeFromCentralInertia(
            spec.mass, [spec.com, 0.0, 0.0], inertia))
        frame = plant.AddFrame(pd.FixedOffsetFrame(
            f'{spec.name}_joint', parent.body_frame(), pd.RigidTransform([spec.joint, 0, 0])))
        joint = plant.AddJoint(pd.RevoluteJoint(f'{spec.name}_joint', frame,
                                                body.body_frame(), z))
        if i < 3:
            plant.AddJointActuator(f'{spec.name}_motor', joint)
        elif pd_springs:
            plant.AddJointActuator(f'{spec.name}_spring', joint).set_controller_gains(
                pd.PdControllerGains(p=k_spring, d=0.0))
        else:
            plant.AddForceElement(pd.RevoluteSpring(joint, 0.0, k_spring))
        parent = body
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    context = plant.CreateDefaultContext()
    q0 = np.zeros(plant.num_positions())
    q0[:3] = THETA0
    plant.SetPositions(context, q0)
    return plant, context, body


def drake_clamped(setup: Setup, chain: Chain) -> FloatArray:
    """
    Clamped f_1..3 of the Drake chain [Hz].

    M: the chain block of ``CalcMassMatrix`` at θ0 (arm locked, beam straight); K: central
    differences (1e-6 rad) of the force elements' generalized forces
    (``CalcForceElementsContribution``, the ``RevoluteSpring`` torques).
    """
    pd = peer('pydrake.all')
    plant, context, _ = drake_plant(setup, chain)
    mass = plant.CalcMassMatrix(context)[3:, 3:]
    forces = pd.MultibodyForces(plant)
    q0 = plant.GetPositions(context)
    stiffness = np.zeros((chain.n, chain.n))
    step = 1e-6
    for k in range(chain.n):
        for sign in (1.0, -1.0):
            q = q0.copy()
            q[3 + k] += sign * step
            plant.SetPositions(context, q)
            plant.CalcForceElementsContribution(context, forces)
            stiffness[:, k] -= sign * forces.generalized_forces()[3:] / (2 * step)
    return chain_hz(mass, stiffness)


def drake_move(setup: Setup, chain: Chain, duration: float, scheme: str = 'implicit_euler',
               time_step: float = 0.0, approximation: str = 'kSap',
               pd_springs: bool = False) -> Run:
    """
    Drake arm + chain on the move, PD torque per 1 ms step by the actuation input port.

    Continuous plant (``time_step`` 0): ``Simulator`` with the integrator ``scheme`` (a name
    of ``ResetIntegratorFromFlags``) in fixed-step mode at DT. Discrete plant: its own step
    (``drake_plant`` for ``approximation`` and ``pd_springs``).
    """
    pd = peer('pydrake.all')
    plant, context, tip_body = drake_plant(setup, chain, time_step, approximation, pd_springs)
    simulator = pd.Simulator(plant, context)
    if not time_step:
        integrator = pd.ResetIntegratorFromFlags(simulator, scheme, DT)
        integrator.set_fixed_step_mode(True)
    context = simulator.get_mutable_context()
    actuation = plant.get_actuation_input_port()
    # The chain's PD "springs" (if any) get no feed-forward and aim at q_d = 0, v_d = 0.
    torque = np.zeros(plant.num_actuators())
    plant.get_desired_state_input_port(pd.default_model_instance()).FixValue(
        context, np.zeros(2 * plant.num_actuators()))
    kp, kd = setup.kp, setup.kd
    tip_point = np.array([tip_body_length(setup, chain), 0.0, 0.0])
    actuation.FixValue(context, torque)
    simulator.Initialize()
    steps = round(duration / DT)
    tip = np.zeros(steps // SAMPLE_STEPS)
    start = time.process_time()
    for k in range(steps):
        q = plant.GetPositions(context)
        v = plant.GetVelocities(context)
        torque[:3] = kp * (reference(k * DT) - q[:3]) - kd * v[:3]
        actuation.FixValue(context, torque)
        simulator.AdvanceTo((k + 1) * DT)
        if (k + 1) % SAMPLE_STEPS == 0:
            tip_position = plant.EvalBodyPoseInWorld(context, tip_body).multiply(tip_point)
            tip[(k + 1) // SAMPLE_STEPS - 1] = tip_deflection(
                setup.params, plant.GetPositions(context)[:3], tip_position)
    spent = time.process_time() - start
    q_end = plant.GetPositions(context)
    if not np.all(np.isfinite(q_end)):
        tip[:] = np.nan
    return Run(spent, duration, tip, float(q_end[2]))


def tip_body_length(setup: Setup, chain: Chain) -> float:
    """Length of the tip segment [m]: the tip is at its distal end."""
    return float(chain.segments(setup.params.beam_length)[-1])


# PyBullet

def chain_urdf(setup: Setup, chain: Chain) -> str:
    """URDF of the arm + chain: fixed base, revolute joints about z at zero angle, no geometry."""
    # The fixed base with an explicit zero mass: without <inertial> PyBullet warns and
    # substitutes 1 kg (unused for a fixed base).
    base = ('<link name="base"><inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" '
            'ixy="0" ixz="0" iyz="0"/></inertial></link>')
    links = [base]
    joints = []
    parent = 'base'
    for spec in chain_bodies(setup.params, chain):
        i = spec.inertia
        links.append(
            f'<link name="{spec.name}"><inertial><origin xyz="{spec.com!r} 0 0"/>'
            f'<mass value="{spec.mass!r}"/><inertia ixx="{i!r}" iyy="{i!r}" izz="{i!r}" '
            'ixy="0" ixz="0" iyz="0"/></inertial></link>')
        joints.append(
            f'<joint name="{spec.name}_joint" type="continuous"><parent link="{parent}"/>'
            f'<child link="{spec.name}"/><origin xyz="{spec.joint!r} 0 0"/>'
            '<axis xyz="0 0 1"/><dynamics damping="0" friction="0"/></joint>')
        parent = spec.name
    # One element a line: PyBullet's URDF reader fails on very long lines (80 segments).
    return '\n'.join(['<robot name="arm_chain">', *links, *joints, '</robot>'])


def pybullet_body(setup: Setup, chain: Chain, timestep: float) -> tuple[Any, int, int]:
    """
    Connect a DIRECT PyBullet client and load the arm + chain from a URDF in a temp dir.

    At θ0, g = 0, link and joint damping off, velocity motors off (forces 0), inertias from
    the file. Returns (pybullet module, client id, body id).
    """
    pb = peer('pybullet')
    client = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, 0, physicsClientId=client)
    pb.setTimeStep(timestep, physicsClientId=client)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / 'arm_chain.urdf'
        path.write_text(chain_urdf(setup, chain))
        body = pb.loadURDF(str(path), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                           physicsClientId=client)
    joints = list(range(pb.getNumJoints(body, physicsClientId=client)))
    for j in joints:
        # PyBullet's default linear and angular damping of 0.04 would damp the beam.
        pb.changeDynamics(body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                          physicsClientId=client)
        pb.resetJointState(body, j, float(THETA0[j]) if j < 3 else 0.0,
                           physicsClientId=client)
    pb.setJointMotorControlArray(body, joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(joints),
                                 physicsClientId=client)
    return pb, client, body


def pybullet_clamped(setup: Setup, chain: Chain) -> FloatArray:
    """
    Clamped f_1..3 of the PyBullet chain [Hz].

    M: the chain block of ``calculateMassMatrix`` at θ0; K = EI/h I exactly, since PyBullet
    has no joint springs: ``pybullet_move`` applies them as joint torques itself.
    """
    pb, client, body = pybullet_body(setup, chain, DT)
    q0 = [*THETA0.tolist(), *[0.0] * chain.n]
    mass = np.array(pb.calculateMassMatrix(body, q0, physicsClientId=client))[3:, 3:]
    pb.disconnect(physicsClientId=client)
    return chain_hz(mass, chain.stiffness(setup.params) * np.eye(chain.n))


def pybullet_move(setup: Setup, chain: Chain, duration: float, timestep: float = DT) -> Run:
    """
    PyBullet arm + chain on the move, ``stepSimulation`` at ``timestep``.

    Before each step ``TORQUE_CONTROL`` sets the PD torques on joints 1-3 (computed at the
    start of each 1 ms period and held over it, as ours) and the spring torques −EI/h q_k at
    the chain's joints (from the state at that step: the springs are explicit, so the step
    must keep ω_max Δt < 2).
    """
    pb, client, body = pybullet_body(setup, chain, timestep)
    joints = list(range(3 + chain.n))
    k_spring = chain.stiffness(setup.params)
    kp, kd = setup.kp, setup.kd
    steps = round(duration / timestep)
    every = round(SAMPLE_STEPS * DT / timestep)
    per_period = round(DT / timestep)
    tip = np.zeros(steps // every)
    pd_torque = np.zeros(3)
    start = time.process_time()
    for k in range(steps):
        states = pb.getJointStates(body, joints, physicsClientId=client)
        q = np.array([s[0] for s in states])
        if k % per_period == 0:  # the PD torque is held over the 1 ms period, as ours
            pd_torque = kp * (reference(k * timestep) - q[:3]) - kd * np.array(
                [s[1] for s in states[:3]])
        torque = np.concatenate((pd_torque, -k_spring * q[3:]))
        pb.setJointMotorControlArray(body, joints, pb.TORQUE_CONTROL, forces=torque.tolist(),
                                     physicsClientId=client)
        pb.stepSimulation(physicsClientId=client)
        if (k + 1) % every == 0:
            tip[(k + 1) // every - 1] = pybullet_tip(setup, pb, client, body, chain)
    spent = time.process_time() - start
    theta3_end = pb.getJointState(body, 2, physicsClientId=client)[0]
    pb.disconnect(physicsClientId=client)
    if not np.all(np.isfinite(tip)):
        tip[:] = np.nan
    return Run(spent, duration, tip, float(theta3_end))


def pybullet_tip(setup: Setup, pb: Any, client: int, body: int, chain: Chain) -> float:
    """u(t, l) [m]: the tip segment's frame (at its joint) plus its length along it."""
    joints = list(range(3 + chain.n))
    angles = np.array([s[0] for s in pb.getJointStates(body, joints, physicsClientId=client)])
    frame = pb.getLinkState(body, joints[-1], computeForwardKinematics=True,
                            physicsClientId=client)[4]
    tip = np.array(frame) + tip_body_length(setup, chain) * unit(float(np.sum(angles)))
    return tip_deflection(setup.params, angles[:3], tip)


# --- report --------------------------------------------------------------------------------

def errors(hz: FloatArray, analytical: FloatArray) -> str:
    """Relative errors of f_1..3 in %."""
    return ' '.join(f'{100 * (f / a - 1):+9.2e}' for f, a in zip(hz, analytical, strict=True))


def frequency_table(setup: Setup, peers: set[str]) -> None:
    analytical = setup.analytical_hz()
    print('1. clamped beam, arm locked, no gravity: f1-3 and errors vs the analytical cantilever '
          f"({', '.join(f'{f:.4f}' for f in analytical)} Hz); eigenvalues of each linearised "
          'system (exact for the discretisation, no time-step error)')
    print(f"{'simulator':<34} {'elements':>8} {'f1 [Hz]':>9} {'f2 [Hz]':>9} {'f3 [Hz]':>9} "
          f"{'err1 %':>9} {'err2 %':>9} {'err3 %':>9}")
    rows: list[tuple[str, int, Callable[[], FloatArray]]] = [
        ('ours (Galerkin, clamped modes)', n, partial(ours_clamped, setup, n))
        for n in OUR_MODES]
    if 'exudyn' in peers:
        rows += [('Exudyn ANCFCable2D', n, partial(exudyn_clamped, setup, n))
                 for n in EXUDYN_ELEMENTS]
    if 'mujoco' in peers:
        rows += [('MuJoCo flexcomp rod, lumped mass', n, partial(mujoco_clamped, setup, n))
                 for n in MUJOCO_EDGES]
        rows += [('MuJoCo flexcomp rod, flexcomp mass', n,
                  partial(mujoco_clamped, setup, n, lumped=False)) for n in MUJOCO_EDGES]
    if peers & {'pydrake', 'pybullet'}:
        rows += [('chain, numpy M (check)', n, partial(chain_numpy_clamped, setup, Chain(n)))
                 for n in CHAIN_SEGMENTS]
        rows += [('chain, joint at clamp, numpy M', n,
                  partial(chain_numpy_clamped, setup, Chain(n, half=False)))
                 for n in CHAIN_SEGMENTS]
    if 'pydrake' in peers:
        rows += [('Drake chain (MultibodyPlant)', n, partial(drake_clamped, setup, Chain(n)))
                 for n in CHAIN_SEGMENTS]
    if 'pybullet' in peers:
        rows += [('PyBullet chain', n, partial(pybullet_clamped, setup, Chain(n)))
                 for n in CHAIN_SEGMENTS]
    for name, n, run in rows:
        hz = run()
        print(f"{name:<34} {n:>8d} {' '.join(f'{f:9.4f}' for f in hz)} {errors(hz, analytical)}")
    if peers & {'pydrake', 'pybullet'}:
        first = next(n for n in range(3, 200) if chain_numpy_clamped(setup, Chain(n))[2]
                     < 1.01 * analytical[2])
        print(f'chain (joints at (k - 1/2) h): mode 3 within 1 % from n = {first}; highest '
              'chain frequency omega_max and omega_max * 1 ms (stable below 2 for '
              'semi-implicit Euler, 1.73 for RK3, never for RK2): '
              + ', '.join(f'n = {n}: {chain_highest_rate(setup, Chain(n)):.0f} rad/s, '
                          f'{chain_highest_rate(setup, Chain(n)) * DT:.2f}'
                          for n in CHAIN_MOVES))


def substeps(setup: Setup, chain: Chain) -> int:
    """Return the steps per 1 ms that keep ω_max Δt ≤ STABLE_RATE_STEP (explicit springs)."""
    return max(1, int(np.ceil(chain_highest_rate(setup, chain) * DT / STABLE_RATE_STEP)))


def move_cases(setup: Setup, peers: set[str], duration: float,
               repeat: int) -> list[tuple[str, int, Callable[[], Run], int]]:
    """(name, elements, run, repeats) of section 2 for the selected peers."""
    cases: list[tuple[str, int, Callable[[], Run], int]] = [
        ('ours (RK4, compiled if numba)', n, partial(ours_move, setup, n, duration), repeat)
        for n in OUR_MODES]
    cases += [('ours, floating frame + stiffening', n,
               partial(ours_move, setup, n, duration, full_model=True), repeat)
              for n in OUR_MODES]
    if 'exudyn' in peers:
        exudyn_solvers = (('TrapezoidalIndex2', 'trapezoidal'),
                          ('GeneralizedAlpha', 'gen.-alpha'))
        for solver, label in exudyn_solvers:
            cases += [(f'Exudyn ANCF, {label}', n,
                       partial(exudyn_move, setup, n, duration, solver), repeat)
                      for n in EXUDYN_ELEMENTS]
    if 'mujoco' in peers:
        for integrator in ('Euler', 'discrete'):
            cases += [(f'MuJoCo rod, {integrator}', n,
                       partial(mujoco_move, setup, n, integrator, duration), repeat)
                      for n in MUJOCO_EDGES]
        cases += [(f'MuJoCo rod, discrete, {FINE_STEP * 1e3:g} ms', n,
                   partial(mujoco_move, setup, n, 'discrete', duration, FINE_STEP), repeat)
                  for n in (10, 20)]
    if 'pydrake' in peers:
        cases += [(f'Drake, {label}', n, partial(drake_move, setup, Chain(n), duration,
                                                 scheme), repeat)
                  for scheme, label in (('runge_kutta3', 'RK3'), ('radau3', 'Radau3'),
                                        ('implicit_euler', 'implicit Euler'))
                  for n in CHAIN_MOVES]
        cases += [(f'Drake, discrete {solver}', n,
                   partial(drake_move, setup, Chain(n), duration, time_step=DT,
                           approximation=f'k{solver}'), repeat)
                  for solver in ('Tamsi', 'Sap') for n in CHAIN_MOVES[:2]]
        cases += [('Drake, discrete Sap, PD springs', n,
                   partial(drake_move, setup, Chain(n), duration, time_step=DT,
                           pd_springs=True), repeat) for n in CHAIN_MOVES]
    if 'pybullet' in peers:
        cases += [('PyBullet, 1 ms', n, partial(pybullet_move, setup, Chain(n), duration),
                   repeat) for n in CHAIN_MOVES[:2]]
        for n in CHAIN_MOVES[1:]:
            m = substeps(setup, Chain(n))
            cases.append((f'PyBullet, {DT * 1e3 / m:.3g} ms ({m} per ms)', n,
                          partial(pybullet_move, setup, Chain(n), duration, DT / m), repeat))
    return cases


def move_table(setup: Setup, peers: set[str], duration: float, repeat: int) -> None:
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
    for name, n, make, repeats in move_cases(setup, peers, duration, repeat):
        try:
            first, rtf = median_run(make, repeats)
        except Exception as error:  # a peer's solver failure is a result, not a crash
            message = str(error).strip().split('\n')[0]
            print(f'{name:<34} {n:>8d} failed: {type(error).__name__}: {message}')
            continue
        deviation = float(np.abs(first.tip - u_ref).max()) / scale
        print(f'{name:<34} {n:>8d} {rtf:>8.1f} {first.cpu_s:>8.3f} '
              f'{1e3 * np.abs(first.tip).max():>12.4f} {100 * deviation:>8.2f} '
              f'{first.theta3_end:>12.6f}')


def rotation_table(setup: Setup, peers: set[str]) -> None:
    print(f'\n3. rigid rotation: arm free (tau = 0, no PD), theta1_dot(0) = {ROTATION_RATE:g} '
          'rad/s, beam undeformed and turning with it; mean u(t, l) over 0.2-1 s (a beam '
          'turning at constant rate stays nearly straight: only the small Coriolis and '
          'centrifugal terms bend it)')
    rows = [(f'ours, N = 8{label}', DT, partial(ours_rotation, setup, 8, full))
            for full, label in ((False, ''), (True, ', floating frame + stiffening'))]
    if 'mujoco' in peers:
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
    parser.add_argument('--peers', default=','.join(PEERS),
                        help=f"comma-separated peers to run (default {','.join(PEERS)})")
    parser.add_argument('--sections', default='1,2,3',
                        help='comma-separated sections to run (default 1,2,3)')
    args = parser.parse_args()
    wanted = [name for name in args.peers.split(',') if name]
    unknown = sorted(set(wanted) - set(PEERS))
    if unknown:
        parser.error(f"unknown peer(s) {', '.join(unknown)}: choose from {', '.join(PEERS)}")
    missing = [name for name in wanted if importlib.util.find_spec(name) is None]
    if missing:
        print(f"{SKIP} (missing: {', '.join(missing)})")
    peers = set(wanted) - set(missing)
    if not peers:
        sys.exit(0)
    versions = [f'{dist} {importlib.metadata.version(dist)}' for name, dist in PEERS.items()
                if name in peers]
    print(', '.join([*versions, f'numpy {np.__version__}']))
    sections = set(args.sections.split(','))
    setup = load_setup()
    if '1' in sections:
        frequency_table(setup, peers)
    if '2' in sections:
        move_table(setup, peers, args.duration, args.repeat)
    if '3' in sections:
        rotation_table(setup, peers)


if __name__ == '__main__':
    main()
