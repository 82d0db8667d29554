"""The user-facing robot object: the robot's files, its analytic kinematics, the constrained
plant and the simplified model, assembled (the facade over ``description``, ``models`` and
``dynamics``)."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .checks import real_number
from .description.params import RobotParams, load_params
from .description.quantities import MAGNITUDE
from .description.resources import robot_file
from .description.setup import RobotSetup, load_setup
from .description.sidefile import parse_side_file, read_side_file
from .description.urdfgen import generate_closures
from .dynamics.mechanism import Mechanism
from .dynamics.plant import Friction, Plant, Springs
from .exceptions import ClosureFileError, KinematicsError, ParameterError, UnknownArgumentError
from .models.beam import TubeArm, hinge_damping, hinge_stiffness
from .models.kinematics import SINGULAR_TOL, DeltaKinematics, left_null_space
from .models.simplified import SimplifiedModel
from .models.tree import TreeLayout, build_tree, flex_joint_indices


class Robot:
    """A Delta-like PKM: ``ik``/``fk``/``jacobian``, the ``plant`` and the ``simplified`` model.

    Use :func:`load_robot` to build one.

    Attributes:
        params: the mechanism's parameters (SI).
        setup: the robot's setup (control period, gains, friction, sensors, workspace, cycles,
            scenarios, replay camera), or None for a robot built in memory without one.
        kin: analytic kinematics.
        mechanism: the Pinocchio tree + closures.
        layout: the naming contract's joint indices and the tree assembly.
        plant: the high-fidelity constrained plant.
        simplified: the paper's simplified model (eqs. 42–51).
        payload: payload on the plant's plate [kg].
    """

    def __init__(self, params: RobotParams, mechanism: Mechanism, *, payload: float,
                 split: float, simplified_payload: float | None = None,
                 setup: RobotSetup | None = None, plant_options: dict[str, Any] | None = None):
        self.params = params
        self.setup = setup
        self.kin = DeltaKinematics(params)
        self.mechanism = mechanism
        self.payload = payload
        self.layout = TreeLayout(mechanism.model, self.kin, mechanism.idx_q_act, mechanism.source)
        options = dict(plant_options or {})
        springs = arm_springs(params, mechanism.model, mechanism.source)
        if springs is not None:
            options["springs"] = springs
        self.plant = Plant(mechanism, assemble=self.layout.from_q, **options)
        self.simplified = SimplifiedModel(
            params, self.kin, split=split,
            payload=payload if simplified_payload is None else simplified_payload)

    @property
    def name(self) -> str:
        return self.params.name

    @property
    def n(self) -> int:
        """Number of actuators."""
        return self.params.n_legs

    def require_setup(self, what: str) -> RobotSetup:
        """The setup, or a :class:`ParameterError` saying ``what`` needs one."""
        if self.setup is None:
            raise ParameterError("setup", None, f"{what} needs the robot's setup file; this robot "
                                 f"({self.name}) was built from parameters without one: pass "
                                 "load_robot(..., setup=...)")
        return self.setup

    def ik(self, X: np.ndarray) -> np.ndarray:
        """Joint angles [rad] for the plate centre X [m]."""
        return self.kin.ik(X)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Plate centre [m] for joint angles q [rad]."""
        return self.kin.fk(q)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J with Ẋ = J q̇ (3 x n) [m/rad]."""
        return self.kin.jacobian(q)

    def assemble(self, X: np.ndarray) -> np.ndarray:
        """Tree configuration (every passive joint) with the plate at X [m], loops closed.

        The result closes every loop to <= 1e-12 m (analytic; checked in the tests).
        """
        return self.layout.from_pose(X)

    def assemble_from_q(self, q: np.ndarray) -> np.ndarray:
        """Tree configuration for actuated angles q [rad] (through the forward kinematics)."""
        return self.layout.from_q(q)

    def rod_forces(self, q_tree: np.ndarray, v_tree: np.ndarray, tau: np.ndarray,
                   internal: np.ndarray | None = None):
        """Axial force of each rod [N] (tension > 0), in closure order, at the tree state under
        the actuator torques τ [N m]: the closure force on the rod end along the rod's axis.

        With ``internal`` (a part of τ [N m], e.g. its internal-force part), also the rod forces
        that part alone causes, ``rod_forces(τ) - rod_forces(τ - internal)``, from the same
        solve (:meth:`~pkm_pin.dynamics.plant.Plant.closure_force_component`): a pair."""
        plant = self.plant
        if internal is None:
            return -plant.closure_force_component(q_tree, v_tree, tau, 2)
        rod, change = plant.closure_force_component(q_tree, v_tree, tau, 2, internal)
        return -rod, -change

    def internal_basis(self, q: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """Orthonormal basis (n x r) of the null space of Aᵀ (A = ∂q/∂X = J⁻¹, n x 3) at q [rad],
        from the analytic kinematics; r = n - 3 (0 for the Delta). The basis, sign included, the
        closed loop records ``tau_internal`` in (:func:`~pkm_pin.models.kinematics.left_null_space`:
        for the SPIDER4 the cofactor vector, whose sign LAPACK's does not always share)."""
        return left_null_space(self.kin.inverse_jacobian(q, X))

    def plate_pose(self, q_tree: np.ndarray) -> pin.SE3:
        """Placement of the plate frame in the base frame for a tree configuration."""
        m, d = self.mechanism.model, self.mechanism.data
        pin.forwardKinematics(m, d, q_tree)  # then the plate's frame only (once a period)
        return pin.updateFramePlacement(m, d, self.mechanism.ee_frame).copy()


def arm_tube(params: RobotParams) -> TubeArm | None:
    """The compliant rear arm's beam (None: rigid arms)."""
    c = params.compliance
    if c is None:
        return None
    return TubeArm(length=params.arm_length, mass=params.arm_mass,
                   outer_diameter=c.outer_diameter, wall=c.wall,
                   youngs_modulus=c.youngs_modulus, density=c.density,
                   loss_factor=c.loss_factor)


def arm_tip_mass(params: RobotParams) -> float:
    """The mass a rear arm's tip carries, for its beam's damping and frequency [kg]: half of
    its forearm and a leg's share of the plate (the simplified model's lumping, split ½)."""
    return 0.5 * params.forearm_mass + params.plate_mass / params.n_legs


def arm_springs(params: RobotParams, model: pin.Model, source: str = "<tree>") -> Springs | None:
    """The hinges' springs and dampers of compliant rear arms (None: rigid or welded arms):
    :func:`~pkm_pin.models.beam.hinge_stiffness` and :func:`~pkm_pin.models.beam.hinge_damping`
    of the arm's tube."""
    idx_q, idx_v = flex_joint_indices(model, params, source)
    if len(idx_v) == 0:
        return None
    tube, n = arm_tube(params), params.compliance.segments
    k = hinge_stiffness(tube, n)
    c = hinge_damping(tube, n, arm_tip_mass(params))
    return Springs(idx_q, idx_v, np.full(len(idx_v), k), np.full(len(idx_v), c))


def setup_friction(setup: RobotSetup) -> Friction:
    """The actuated-joint friction of a robot's setup file."""
    f = setup.friction
    return Friction(viscous=f["viscous"], coulomb=f["coulomb"], smoothing=f["smoothing"])


def robot_setup(name: str) -> RobotSetup:
    """The setup file of robot ``name`` (validated against its parameter file), without building
    the robot."""
    params = load_params(robot_file(name, "toml"))
    setup = load_setup(robot_file(name, "setup"), params.n_legs)
    if setup.name != name:
        raise ParameterError("robot.name", setup.name, f"must be the file's stem '{name}'",
                             setup.file)
    return setup


def load_robot(name: str = "delta", payload: float = 0.0, *, params: RobotParams | None = None,
               setup: RobotSetup | None = None, split: float = 0.5,
               forearm: str = "distributed", friction: Friction | None = None,
               simplified_payload: float | None = None, **plant_options: Any) -> Robot:
    """Load a robot by name (its files on the robot search path) or from explicit parameters.

    Args:
        name: robot name, e.g. "delta" (see :func:`~pkm_pin.description.resources.available_robots`).
        payload: payload on the plant's plate [kg] (the paper's is ``params.payload_mass``).
        params: parameters to use instead of ``<name>.toml``; the URDF and closures are then
            generated in memory (e.g. a 4-leg variant), and the robot has only the ``setup``
            given here (none by default).
        setup: a setup to use instead of ``<name>.setup.toml``.
        split: forearm-mass fraction at the elbow in the simplified model (paper: 0.5).
        forearm: "distributed" plant or "lumped" degenerate plant (see
            :func:`~pkm_pin.models.tree.build_tree`).
        friction: actuated-joint friction of the plant (None: frictionless; the scenarios use
            the setup's, :func:`setup_friction`).
        simplified_payload: payload the simplified model assumes (default: ``payload``).
        **plant_options: passed to :class:`~pkm_pin.dynamics.plant.Plant` (max_step,
            residual_bound, integrator, ...).

    Raises:
        UnknownNameError: no such robot (lists the nearest and the known ones).
        UnknownArgumentError: an unknown keyword (names it, the nearest and every allowed one).
        ParameterError: an argument out of range or of the wrong type (names it); or a robot
            file is invalid (names it, as ClosureFileError and RobotFileError do).
    """
    _check_plant_options(plant_options)
    payload = real_number(payload, "payload", unit="kg", low=0.0, high=MAGNITUDE["mass"])
    if simplified_payload is not None:
        simplified_payload = real_number(simplified_payload, "simplified_payload", unit="kg",
                                         low=0.0, high=MAGNITUDE["mass"])
    split = real_number(split, "split", low=0.0, high=1.0)
    for key, value, kind in (("params", params, RobotParams), ("setup", setup, RobotSetup),
                             ("friction", friction, Friction)):
        if value is not None and not isinstance(value, kind):
            raise ParameterError(key, value, f"must be a {kind.__name__} or None")
    if not isinstance(name, str):
        raise ParameterError("name", name, "must be a robot name (str)")
    if params is None:
        toml = robot_file(name, "toml")
        params = load_params(toml)
        if params.name != name:
            raise ParameterError("robot.name", params.name, f"must be the file's stem '{name}'",
                                 str(toml))
        if setup is None:
            setup = robot_setup(name)
        urdf = robot_file(name, "urdf")
        source = str(robot_file(name, "closures"))
        side = read_side_file(source)
        if side.urdf is not None and side.urdf != urdf.name:
            raise ClosureFileError(f"closure file {source}: urdf = {side.urdf!r} must name the "
                                   f"robot's URDF '{urdf.name}'")
    else:
        urdf = None
        source = f"<generated closures of {params.name}>"
        side = parse_side_file(generate_closures(params), source)
    model = build_tree(params, urdf, payload=payload, forearm=forearm, split=split)
    mech = Mechanism(model, side.closures, side.actuated, side.end_effector, source=source)
    if len(mech.idx_v_act) != params.n_legs:
        raise ClosureFileError(f"closure file {source}: {len(mech.idx_v_act)} actuated joints "
                               f"for {params.n_legs} legs (base.n_legs)")
    if friction is not None:
        plant_options["friction"] = friction
    robot = Robot(params, mech, payload=payload, split=split, setup=setup,
                  simplified_payload=simplified_payload, plant_options=plant_options)
    _check_nominal_pose(robot)
    return robot


#: The Plant's keywords that load_robot sets itself (from the robot's files and layout).
_PLANT_SET_HERE = ("self", "mechanism", "assemble", "springs", "friction")


def _check_plant_options(options: dict[str, Any]) -> None:
    """Unknown keywords of :func:`load_robot` (``**plant_options`` goes to the Plant): named,
    with the nearest and every allowed one, before any file is read."""
    plant = [k for k in inspect.signature(Plant.__init__).parameters if k not in _PLANT_SET_HERE]
    own = [k for k in inspect.signature(load_robot).parameters if k != "plant_options"]
    for key in options:
        if key not in plant:
            raise UnknownArgumentError("load_robot", key, own + plant)


def _check_nominal_pose(robot: Robot) -> None:
    """The kinematics must serve the robot's nominal pose: the centre of its workspace box (or,
    without a setup, the symmetric pose q_i = 0.5 rad) is reachable and away from singularities.

    Raises:
        ParameterError: with the reason (which leg, which singularity).
    """
    kin = robot.kin
    try:
        if robot.setup is not None:
            where = "workspace"
            X = 0.5 * (robot.setup.workspace_low + robot.setup.workspace_high)
            q = kin.ik(X)
            bound = robot.setup.parallel_measure_min
        else:
            where = "base.leg_azimuths"
            q = np.full(robot.n, 0.5)
            X = kin.fk(q)
            bound = SINGULAR_TOL
        measure = kin.singularity_measures(q, X)
    except KinematicsError as exc:
        raise ParameterError(where, "nominal pose", f"the kinematics cannot serve it: {exc}",
                             robot.setup.file if robot.setup is not None else robot.params.file
                             ) from None
    if measure.parallel < bound:
        raise ParameterError(where, "nominal pose", f"parallel-singularity measure "
                             f"{measure.parallel:.3g} below {bound:g} at X = {X.tolist()} m",
                             robot.setup.file if robot.setup is not None else robot.params.file)


class ClosedLoopRobot:
    """Any closed-loop robot read from its files: the tree and closures, the constrained plant,
    the kinematics and the exact model in actuated coordinates.

    Use :func:`load_closed_loop` to build one.

    Attributes:
        files: what was read (:class:`~pkm_pin.description.formats.ClosedLoopFiles`).
        mechanism: the Pinocchio tree + closures.
        kin: assembly, FK, Jacobian and IK in actuated coordinates.
        exact: the exact model (M_a, C_a, G_a, inverse dynamics) the controllers can use.
        plant: the high-fidelity constrained plant.
    """

    def __init__(self, files, frame: str | None = None, plant_options: dict[str, Any] | None = None):
        from .models.generic import ClosedLoopKinematics, ExactModel

        self.files = files
        src = Path(files.sources[0])
        # The collection names every robot robot.urdf: its folder names it then.
        self.name = src.parent.name if src.stem == "robot" and src.parent.name else src.stem
        self.mechanism = Mechanism(files.model, files.side.closures, files.side.actuated,
                                   end_effector=files.side.end_effector,
                                   source=files.sources[-1])
        self.kin = ClosedLoopKinematics(self.mechanism, frame)
        self.exact = ExactModel(self.kin)
        self.plant = Plant(self.mechanism, assemble=self.kin.assemble, **(plant_options or {}))

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return self.mechanism.n_act


def load_closed_loop(path: str, closures: str | None = None, *, frame: str | None = None,
                     plant_options: dict[str, Any] | None = None) -> ClosedLoopRobot:
    """Load any closed-loop robot: URDF + ``.closures.toml``, Extended URDF (URDF + YAML), or
    MJCF with equality constraints (:mod:`~pkm_pin.description.formats`).

    Args:
        path: the URDF or MJCF file.
        closures: the closure file of a URDF (default: the one beside it).
        frame: the end-effector frame for FK, the Jacobian and IK (default: the files').
        plant_options: keyword arguments of :class:`~pkm_pin.dynamics.plant.Plant`.
    """
    from .description.formats import load_closed_loop_files

    return ClosedLoopRobot(load_closed_loop_files(path, closures), frame, plant_options)
