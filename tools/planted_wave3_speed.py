# ruff: noqa: E501  (the probes are scripts kept as data, and a planted line stays one line)
"""Issue 26, item 3, wave 3, area ``speed``: realistic one-line bugs in session 7's speed work
(issue 23: the SPIDER4's kinematics on Python floats and the parallel-singularity shortcut, eq.
52's projection from the cofactor null vector, the rod forces' internal part from the same
solve, the compliant plant's exponential integrator etd4), written by a reviewer who read only
their code and docs (src/pkm_pin, docs/speed.md, docstrings), never the tests. Loaded by
:func:`tools.planted_bugs.wave3`::

    python tools/planted_bugs.py --verify --wave 3 --features ...
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --json docs/planted_wave3_speed.json
"""

#: (feature, bug, file under src/pkm_pin, the line's text (exactly once there), the planted text).
BUGS = [
    # -- spider4 kinematics: J⁻¹ and fk on Python floats, the elbows' cache, det G/(tr G)³ -----
    ("spider4 kinematics", "the elbows' cache keyed on float32 q (a nearby q gets the old elbows)",
     "models/kinematics.py",
     'key = struct.pack(f"{len(q)}d", *q)',
     'key = struct.pack(f"{len(q)}f", *q)'),
    ("spider4 kinematics", "a NaN or infinite joint angle is let through (the element test's not dropped)",
     "models/kinematics.py",
     "(not math.isfinite(q.sum()) and not np.all(np.isfinite(q)))",
     "(not math.isfinite(q.sum()) and np.all(np.isfinite(q)))"),
    ("spider4 kinematics", "the serial-singularity measure of J⁻¹ takes the largest abs(B_i), not the smallest",
     "models/kinematics.py",
     "serial = min(abs(b) for b in B) / (L * self.l)",
     "serial = max(abs(b) for b in B) / (L * self.l)"),
    ("spider4 kinematics", "the SVD runs only where det G/(tr G)^3 says the pose is far (the not dropped)",
     "models/kinematics.py",
     "if not gram_ratio_bound(rows) > 2.0 * SINGULAR_TOL**2:",
     "if gram_ratio_bound(rows) > 2.0 * SINGULAR_TOL**2:"),
    ("spider4 kinematics", "gram_ratio_bound divides det G by (tr G)^2, not (tr G)^3 (not a lower bound)",
     "models/kinematics.py",
     "return det / tr**3 if tr > 0.0 else 0.0",
     "return det / tr**2 if tr > 0.0 else 0.0"),
    # -- eq. 52 null vector: the cofactor vector of the 4 x 3 J⁻¹, eq. 52 as I - N Nᵀ ------------
    ("eq. 52 null vector", "the third cofactor gets the alternating sign twice (N is not null)",
     "models/kinematics.py",
     "n2 = d1 * ab[0] - d2 * ab[1] + d3 * ab[2]  # det(a, b, d)",
     "n2 = -(d1 * ab[0] - d2 * ab[1] + d3 * ab[2])  # det(a, b, d)"),
    ("eq. 52 null vector", "the null vector's sign flipped against the documented cofactor/LAPACK convention",
     "models/kinematics.py",
     "return np.array([[n0 / norm], [n1 / norm], [n2 / norm], [n3 / norm]])",
     "return -np.array([[n0 / norm], [n1 / norm], [n2 / norm], [n3 / norm]])"),
    ("eq. 52 null vector", "eq. 52 keeps the internal part N Nᵀ Γ instead of removing it",
     "sim/closed_loop.py",
     "tau = tau - N @ (N.T @ tau)",
     "tau = N @ (N.T @ tau)"),
    ("eq. 52 null vector", "the SVD fallback of left_null_space keeps one column too many (off by one)",
     "models/kinematics.py",
     "return left_singular_vectors(a)[:, a.shape[1]:]",
     "return left_singular_vectors(a)[:, a.shape[1] - 1:]"),
    # -- rod forces: closure_force_component, the internal part from the same solve -------------
    ("rod forces", "the rod force's sign flipped (compression > 0 against the documented tension > 0)",
     "robot.py",
     "return -plant.closure_force_component(q_tree, v_tree, tau, 2)",
     "return plant.closure_force_component(q_tree, v_tree, tau, 2)"),
    ("rod forces", "the internal part's rod forces keep lambda's sign (the minus left out of the pair)",
     "robot.py",
     "return -rod, -change",
     "return -rod, change"),
    ("rod forces", "closure_force_component accepts axis 3 (reads the next closure's x)",
     "dynamics/plant.py",
     "if not 0 <= axis < 3 or",
     "if not 0 <= axis <= 3 or"),
    ("rod forces", "the closed loop hands the internal coordinates c, not the torque N c, to the rod solve",
     "sim/closed_loop.py",
     "plant.q, plant.v, tau, N @ c)",
     "plant.q, plant.v, tau, c)"),
    # -- etd4: the exponential RK4, its linearisation, the friction-band redo, its counters -----
    ("etd4", "the linearisation interval's default 50 ms, not the documented 5 ms",
     "dynamics/integrators.py",
     "refresh: float = 5e-3,",
     "refresh: float = 5e-2,"),
    ("etd4", "the friction band is abs(v) < smoothing, not the documented 5 smoothing widths",
     "dynamics/plant.py",
     "return bool((np.abs(va) < self.FRICTION_BAND * fr.smoothing).any()",
     "return bool((np.abs(va) < fr.smoothing).any()"),
    ("etd4", "Plant.reset does not reset etd4 (the old linearisation and counters carry over)",
     "dynamics/plant.py",
     'if hasattr(self._step, "reset"):',
     'if hasattr(self._step, "restart"):'),
    ("etd4", "the Coulomb friction's slope in the linearisation multiplied by the smoothing, not divided",
     "dynamics/plant.py",
     "(fr.viscous + fr.coulomb / fr.smoothing",
     "(fr.viscous + fr.coulomb * fr.smoothing"),
    ("etd4", "load_robot refuses integrator= (treated as a keyword it sets itself)",
     "robot.py",
     '_PLANT_SET_HERE = ("self", "mechanism", "assemble", "springs", "friction")',
     '_PLANT_SET_HERE = ("self", "mechanism", "assemble", "springs", "friction", "integrator")'),
]

#: The test files run on a feature's bugs, chosen by file NAME only (the reviewer had not read them).
TESTS = {
    "spider4 kinematics": ["tests/test_kinematics.py", "tests/test_speed.py", "tests/test_spider4.py"],
    "eq. 52 null vector": ["tests/test_spider4.py", "tests/test_speed.py", "tests/test_mutation_sim.py"],
    "rod forces": ["tests/test_spider4.py", "tests/test_plant.py", "tests/test_speed.py"],
    "etd4": ["tests/test_integrators_etd.py", "tests/test_compliance.py", "tests/test_plant.py"],
}

_KIN = r'''
import numpy as np
from pkm_pin.exceptions import KinematicsError, SingularityError
from pkm_pin.models.kinematics import gram_ratio_bound
from pkm_pin.robot import load_robot
np.set_printoptions(precision=17)
rob = load_robot("spider4")
k = rob.kin
q = rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high) + np.array([0.03, -0.02, 0.01]))
print("fk", repr(k.fk(q)))
q2 = rob.ik(k.fk(q) + np.array([0.0, 1e-11, 0.0]))
print("fk nearby", repr(k.fk(q2)), "Jinv nearby", repr(k.inverse_jacobian(q2)))
print("Jinv", repr(k.inverse_jacobian(q)))
print("jdot", repr(k.jdot(q, np.array([0.5, -1.0, 0.2, 0.3]))))
for bad in ([np.nan, 0.5, 0.5, 0.5], [0.5, np.inf, 0.5, 0.5]):
    try:
        print("bad q accepted", k.fk(np.array(bad)))
    except KinematicsError as exc:
        print("bad q refused:", str(exc)[:70])
qs = np.full(4, 0.5)
C = k.elbows(qs) - k.r * k.u
for label, X in (("parallel", C.mean(axis=0)), ):
    try:
        print(label, "accepted", k.inverse_jacobian(qs, X))
    except SingularityError as exc:
        print(label, "refused:", str(exc)[:90])
d1, _ = k.elbow_derivatives(q)
Cq = k.elbows(q) - k.r * k.u
w = np.cross(d1[0], k.u[0])
X = Cq[0] + k.l * w / np.linalg.norm(w) + 1e-9 * d1[0] / np.linalg.norm(d1[0])  # B_0 = 1e-9 l abs(E_0')
try:
    print("serial accepted", k.inverse_jacobian(q, X))
except SingularityError as exc:
    print("serial refused:", str(exc)[:90])
print("gram bound", repr(gram_ratio_bound([(2.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 2.0)])),
      repr(gram_ratio_bound([(1.0, 2.0, 0.0), (0.0, 1.0, 3.0), (1.0, 0.0, 1.0), (0.5, 0.5, 0.5)])))
'''
_EQ52 = r'''
import numpy as np
from pkm_pin.control.registry import controller_for
from pkm_pin.models.kinematics import left_null_space
from pkm_pin.robot import load_robot, robot_setup
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.studies.scenarios import get_scenario, scenario_reference
np.set_printoptions(precision=12)
rob = load_robot("spider4")
Jinv = rob.kin.inverse_jacobian(rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high) + np.array([0.03, -0.02, 0.01])))
N = left_null_space(Jinv)
print("N", N.ravel(), "N^T Jinv", np.abs(N.T @ Jinv).max() < 1e-12, "SVD's", np.abs(np.abs(N.ravel()) - np.abs(np.linalg.svd(Jinv)[0][:, 3])).max() < 1e-12)
A = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 2.0, 1.0]])
M = left_null_space(A)
print("5x3 null", M.shape, np.abs(M.T @ A).max() < 1e-12)
setup = robot_setup("spider4")
traj = scenario_reference(rob, setup, get_scenario(setup, 1), cycles=1).head(20)
for proj in (None, False):
    run = simulate(rob, controller_for(rob, "pidff"), traj, project_redundancy=proj)
    print(proj, "tau", run.tau[[1, -1]])
    print(proj, "tau_internal", run.tau_internal[[1, -1]].ravel())
    print(proj, "rod internal", run.rod_force_internal[-1])
    print(proj, "q", run.q[-1])
'''
_RODS = r'''
import numpy as np
from pkm_pin.exceptions import ParameterError
from pkm_pin.robot import load_robot
np.set_printoptions(precision=12)
for name in ("delta", "spider4"):
    rob = load_robot(name)
    n = rob.params.n_legs
    q = rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high))
    p = rob.plant
    p.reset_actuated(q)
    tau = p.inverse_dynamics(q, np.zeros(n), np.zeros(n))
    print(name, "rod forces at rest", rob.rod_forces(p.q, p.v, tau))
    dt = np.linspace(0.5, -0.5, n)
    rod, change = rob.rod_forces(p.q, p.v, tau, dt)
    print(name, "rod and change", rod, change, "two solves", rod - rob.rod_forces(p.q, p.v, tau - dt))
    for axis in (0, 3):
        try:
            print(name, "axis", axis, p.closure_force_component(p.q, p.v, tau, axis))
        except ParameterError as exc:
            print(name, "axis", axis, "refused:", str(exc)[:80])
from pkm_pin.control.registry import controller_for
from pkm_pin.robot import robot_setup
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.studies.scenarios import get_scenario, scenario_reference
rob = load_robot("spider4")
setup = robot_setup("spider4")
traj = scenario_reference(rob, setup, get_scenario(setup, 1), cycles=1).head(15)
run = simulate(rob, controller_for(rob, "pidff"), traj, project_redundancy=False)
print("loop rod", run.rod_force[-1], "internal", run.rod_force_internal[-1])
'''
_ETD4 = r'''
import numpy as np
from pkm_pin.dynamics.plant import Friction
from pkm_pin.exceptions import ParameterError, UnknownArgumentError
from pkm_pin.robot import load_robot
np.set_printoptions(precision=14)
fr = Friction(viscous=np.array([0.02, 0.05, 0.1]), coulomb=np.array([0.3, 0.1, 0.2]), smoothing=0.05)
for label, f in (("friction", fr), ("none", None)):
    try:
        rob = load_robot("delta", friction=f, integrator="etd4", max_step=0.5e-3)
    except (ParameterError, UnknownArgumentError) as exc:
        print(label, "refused:", exc)
        continue
    p = rob.plant
    for run in range(2):
        p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([0.3, -0.2, 0.01]))
        for _ in range(30):
            p.step(np.array([1.0, -2.0, 0.5]), 1e-3)
        print(label, run, "q_act", p.q_act, "stats", p._step.stats)
    L = p.linearisation(p.q, p.v, np.array([1.0, -2.0, 0.5]))
    print(label, "L", L.shape, L[p._nv:, p._nv:][:, p._iv].round(6)[p._iv].tolist())
'''

#: What a user sees of each feature (every bug of the feature changes its output).
PROBES = {"spider4 kinematics": _KIN, "eq. 52 null vector": _EQ52, "rod forces": _RODS, "etd4": _ETD4}

#: For every bug, the test that catches it: (new, file, function). new: written in
#: tests/test_contracts_wave3_speed.py for a bug the before measurement missed; otherwise the
#: existing test that caught it first there (docs/planted_wave3_speed.json's "by").
CATCHERS: dict[str, tuple[bool, str, str]] = {
    "the elbows' cache keyed on float32 q (a nearby q gets the old elbows)":
        (True, 'tests/test_contracts_wave3_speed.py', 'test_fk_and_inverse_jacobian_at_a_nearby_q_are_a_fresh_kinematics_answer'),
    "a NaN or infinite joint angle is let through (the element test's not dropped)":
        (True, 'tests/test_contracts_wave3_speed.py', 'test_a_non_finite_joint_angle_is_refused_as_not_finite'),
    'the serial-singularity measure of J⁻¹ takes the largest abs(B_i), not the smallest':
        (True, 'tests/test_contracts_wave3_speed.py', 'test_inverse_jacobian_refuses_a_serial_singular_pose'),
    'the SVD runs only where det G/(tr G)^3 says the pose is far (the not dropped)':
        (False, 'tests/test_speed.py', 'test_inverse_jacobian_raises_at_a_parallel_singularity_where_the_svd_says'),
    'gram_ratio_bound divides det G by (tr G)^2, not (tr G)^3 (not a lower bound)':
        (False, 'tests/test_speed.py', 'test_gram_ratio_bound_never_exceeds_the_squared_singular_value_ratio'),
    'the third cofactor gets the alternating sign twice (N is not null)':
        (False, 'tests/test_speed.py', 'test_left_null_space_is_the_svd_null_space'),
    "the null vector's sign flipped against the documented cofactor/LAPACK convention":
        (False, 'tests/test_speed.py', 'test_left_null_space_is_the_svd_null_space'),
    'eq. 52 keeps the internal part N Nᵀ Γ instead of removing it':
        (False, 'tests/test_spider4.py', 'test_projection_removes_the_internal_torque_in_closed_loop'),
    'the SVD fallback of left_null_space keeps one column too many (off by one)':
        (False, 'tests/test_speed.py', 'test_left_null_space_is_the_svd_null_space'),
    "the rod force's sign flipped (compression > 0 against the documented tension > 0)":
        (False, 'tests/test_speed.py', 'test_rod_forces_internal_part_from_one_solve_is_the_difference_of_two'),
    "the internal part's rod forces keep lambda's sign (the minus left out of the pair)":
        (False, 'tests/test_speed.py', 'test_rod_forces_internal_part_from_one_solve_is_the_difference_of_two'),
    "closure_force_component accepts axis 3 (reads the next closure's x)":
        (True, 'tests/test_contracts_wave3_speed.py', 'test_closure_force_component_refuses_axis_3_and_is_a_column_of_closure_forces'),
    'the closed loop hands the internal coordinates c, not the torque N c, to the rod solve':
        (True, 'tests/test_contracts_wave3_speed.py', 'test_closed_loop_rod_force_internal_is_the_internal_torques_rod_forces'),
    "the linearisation interval's default 50 ms, not the documented 5 ms":
        (True, 'tests/test_contracts_wave3_speed.py', 'test_load_robot_selects_etd4_and_it_linearises_every_5_ms'),
    'the friction band is abs(v) < smoothing, not the documented 5 smoothing widths':
        (False, 'tests/test_integrators_etd.py', 'test_friction_band_is_where_the_coulomb_tanh_turns'),
    'Plant.reset does not reset etd4 (the old linearisation and counters carry over)':
        (False, 'tests/test_integrators_etd.py', 'test_etd4_keeps_the_compliant_delta_closed_and_is_deterministic'),
    "the Coulomb friction's slope in the linearisation multiplied by the smoothing, not divided":
        (True, 'tests/test_contracts_wave3_speed.py', 'test_linearisation_friction_slope_matches_finite_differences'),
    'load_robot refuses integrator= (treated as a keyword it sets itself)':
        (False, 'tests/test_integrators_etd.py', 'test_etd4_is_fourth_order'),
}

#: None: every bug is caught.
UNCAUGHT: dict[str, str] = {}
