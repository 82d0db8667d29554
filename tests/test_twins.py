"""The fast paths' twins (issue: session 7's Python-float paths beside array paths): each law's
or kinematic function's contract, checked on EVERY path a user can take, so that a bug in
either copy fails a contract test (not only an equality-between-twins test).

The expected values are written here from the documented formulas (the laws of
control/laws.py's docstring, the elbow E_i = (R + L cos q_i) u_i - L sin q_i e_z of
models/kinematics.py's docstring) or measured independently (finite differences of ``ik`` and of
``potential``, the SVD of numpy, the cofactor vector by determinants): never read back from the
code under test.

How a user takes each path (the fixtures force them):

* PIDFF: float64 joint vectors without anti-windup take the Python-float loop at once;
  anything else (lists, other dtypes, ``anti_windup = "clamp"``) is converted and checked first
  (until session 8: a second, array copy of the law).
* FF-ST-SMC / CT-ST-SMC: ``anti_windup = "off"`` returns from the clamp at once; ``"clamp"``
  computes the wind-up mask (all False below the torque limit).
* DeltaKinematics: a float64 X of shape (3,) takes the float ``_AB_f``/J⁻¹ code; any other X
  (a list, a (1, 3) array, ints) is checked and converted first (until session 8: an array
  copy of _AB and of J⁻¹). ``fk`` (one sample, floats)
  and ``fk_many`` (N samples, arrays) are two codes of one closed form.
* left_null_space: the cofactor vector for a 4 x 3 matrix, the SVD elsewhere (other shapes, a
  zero cofactor vector).
* eq. 52: control.redundancy.redundancy_projection (pinv, model_error's) and I - N Nᵀ from
  left_null_space (the closed loop's).
"""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

import pkm_pin
from pkm_pin.control import CTSTSMC, FFSTSMC, PIDFF, JointReference
from pkm_pin.control.gains import PIDGains, STSMCGains
from pkm_pin.control.redundancy import redundancy_projection
from pkm_pin.exceptions import KinematicsError, SingularityError
from pkm_pin.models import kinematics as kin_mod
from pkm_pin.models.kinematics import SINGULAR_TOL, left_null_space

EZ = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def robots():
    return {name: pkm_pin.load_robot(name) for name in ("delta", "spider4")}


def _poses(kin, n, seed):
    """n poses (q, X) within 6 cm of the pose with every arm 0.4 rad below the horizontal."""
    rng = np.random.default_rng(seed)
    X0 = kin.fk(np.full(kin.n, 0.4))
    out = []
    while len(out) < n:
        X = X0 + rng.uniform(-0.06, 0.06, 3)
        try:
            out.append((kin.ik(X), X))
        except pkm_pin.exceptions.PkmError:
            continue
    return out


def _elbows(kin, q):
    """E_i = (R + L cos q_i) u_i - L sin q_i e_z (the module docstring's elbow)."""
    q = np.asarray(q, dtype=float)
    return (kin.R + kin.L * np.cos(q))[:, None] * kin.u - (kin.L * np.sin(q))[:, None] * EZ


# -- the laws -----------------------------------------------------------------------------------

N_STEPS = 40
DT = 1e-3


def _law_setup(n, seed=5):
    """A hand-made reference (smooth, any values: the laws are pure arithmetic on it), errors
    e ~ 2e-3 rad, ė ~ 0.05 rad/s, an exactly zero error on joint 0 at step 3, and a
    feedforward (N, n) [N m] given to reset (the law adds it; its model is not under test)."""
    rng = np.random.default_rng(seed)
    t = np.arange(N_STEPS)[:, None] * DT
    phase = np.arange(n)[None, :]
    q_d = 0.4 + 0.1 * np.sin(3.0 * t + phase)
    qd_d = 0.3 * np.cos(3.0 * t + phase)
    qdd_d = -0.9 * np.sin(3.0 * t + phase)
    e = 2e-3 + rng.normal(scale=1e-3, size=(N_STEPS, n))  # a drift: ∫e grows
    ed = rng.normal(scale=5e-2, size=(N_STEPS, n))
    e[3, 0] = ed[3, 0] = 0.0
    ff = rng.normal(scale=20.0, size=(N_STEPS, n))
    return JointReference(q_d, qd_d, qdd_d), e, ed, ff


#: How a test calls the law: (anti_windup, torque limit [N m], how q and q̇ are passed).
LAW_PATHS = {
    "floats": ("off", np.inf, lambda x: x),                  # float64 arrays, no anti-windup
    "lists": ("off", np.inf, lambda x: x.tolist()),          # another input: the other path
    "float32": ("off", np.inf, lambda x: x.astype(np.float32)),
    "clamp-unsaturated": ("clamp", np.inf, lambda x: x),     # the wind-up mask, all False
    "clamp-saturating": ("clamp", 30.0, lambda x: x),        # the mask, some joints True
}


@pytest.fixture(params=list(LAW_PATHS))
def law_path(request):
    return LAW_PATHS[request.param]


def _measured(ref, e, ed, k, as_input):
    """q = q_d - e, q̇ = q̇_d - ė as the path passes them, and their float64 values (a float32
    input is rounded: the law sees the rounded numbers, the hand formula uses them too)."""
    q_in, qd_in = as_input(ref.q[k] - e[k]), as_input(ref.qd[k] - ed[k])
    return q_in, qd_in, np.asarray(q_in, dtype=float), np.asarray(qd_in, dtype=float)


def test_pidff_is_its_law_on_every_path(robots, law_path):
    """Γ = ff + Kp e + Kd ė + Ki ∫e, ∫e forward Euler updated before use; with "clamp" a
    joint's increment is not taken in a period where abs(Γ) > limit and sign(Ki e dt) =
    sign(Γ) (Γ then recomputed with the held integral). Per-joint distinct gains (a swap of
    joints or gains shows). Bound 1e-12 of the torque's size: the same sums in another order."""
    aw, limit, as_input = law_path
    model = robots["delta"].simplified
    n = model.kin.n
    ref, e, ed, ff = _law_setup(n)
    Kp, Kd, Ki = np.array([700.0, 720.0, 750.0]), np.array([2.0, 2.5, 3.0]), \
        np.array([3600.0, 3000.0, 4200.0])
    ctl = PIDFF(model, PIDGains(Kp=Kp, Kd=Kd, Ki=Ki), anti_windup=aw)
    ctl.reset(ref, DT, feedforward=ff, torque_limit=limit)
    integral, held = np.zeros(n), 0
    for k in range(N_STEPS):
        q_in, qd_in, q, qd = _measured(ref, e, ed, k, as_input)
        tau = ctl.torque(k, q_in, qd_in)
        ek, edk = ref.q[k] - q, ref.qd[k] - qd
        inc = ek * DT
        hand = ff[k] + Kp * ek + Kd * edk + Ki * (integral + inc)
        wound = (np.abs(hand) > limit) & (np.sign(Ki * inc) == np.sign(hand))
        held += int(wound.sum())
        integral = integral + np.where(wound, 0.0, inc)
        hand = ff[k] + Kp * ek + Kd * edk + Ki * integral
        assert np.abs(tau - hand).max() <= 1e-12 * np.abs(hand).max(), (k, tau, hand)
        assert np.abs(ctl.integral - integral).max() <= 1e-15, k
    assert np.abs(Ki * integral).max() > 0.1  # the integral term is 1e10 x the bound [N m]
    assert (held > 0) == (limit < np.inf)  # the saturating path does clamp


def test_pidff_refuses_joint_vectors_of_the_wrong_size(robots):
    """A scalar q (numpy would broadcast it to every joint) or one of the wrong length is a
    ParameterError naming the argument, on the path that converts (the float path needs
    float64 vectors of the robot's size by construction)."""
    from pkm_pin.exceptions import ParameterError
    model = robots["delta"].simplified
    ref, _, _, ff = _law_setup(3)
    ctl = PIDFF(model, PIDGains(Kp=700.0, Kd=2.0, Ki=3600.0))
    ctl.reset(ref, DT, feedforward=ff)
    good = ref.q[0].tolist()
    for bad, name in ((0.4, "q"), (good[:2], "q"), ([good], "q"), ("abc", "q")):
        with pytest.raises(ParameterError, match=f"torque: {name}'"):
            ctl.torque(0, bad, good)
    with pytest.raises(ParameterError, match="torque: qd'"):
        ctl.torque(0, good, 0.0)
    # a wrong length is shown by its shape, as it is (not quoted as a string: "'<shape (2,)>'")
    with pytest.raises(ParameterError, match=r"torque: q' = <shape \(2,\)>: needs 3 real"):
        ctl.torque(0, np.array(good[:2]), good)


def _st_hand(K1, K2, K3, Lam, e, ed, w, limit, ff_k):
    """One period of the super-twisting term: s = ė + Λ e, u = K1 s + K2 abs(s)^½ sign s + w,
    ẇ = K3 sign s (forward Euler); the increment is not taken where the output ``ff_k + u``
    exceeds the limit with the increment's sign. Returns u, the next w."""
    s = ed + Lam * e
    u = K1 * s + K2 * np.sqrt(np.abs(s)) * np.sign(s) + w
    inc = DT * K3 * np.sign(s)
    out = ff_k + u
    wound = (np.abs(out) > limit) & (np.sign(inc) == np.sign(out))
    return u, w + np.where(wound, 0.0, inc), int(wound.sum())


ST_GAINS = dict(Lambda=np.array([300.0, 360.0, 400.0]), K1=np.array([0.25, 0.3, 0.2]),
                K2=np.array([1.5, 1.2, 1.8]), K3=np.array([2.0, 2.5, 1.5]))


def test_ff_st_smc_is_eq20_on_every_path(robots, law_path):
    """Eq. 20: Γ = ff + K1 s + K2 abs(s)^½ sign(s) + w, ẇ = K3 sign(s), w updated after use;
    "clamp" holds w where Γ saturates with the increment's sign (base.py's rule). Bound 1e-13
    of the torque's size: the same few operations in another order."""
    aw, limit, as_input = law_path
    model = robots["delta"].simplified
    n = model.kin.n
    ref, e, ed, ff = _law_setup(n, seed=6)
    g = ST_GAINS
    ctl = FFSTSMC(model, STSMCGains(**g), anti_windup=aw)
    ctl.reset(ref, DT, feedforward=ff * 1.5, torque_limit=limit)
    w, held = np.zeros(n), 0
    for k in range(N_STEPS):
        q_in, qd_in, q, qd = _measured(ref, e, ed, k, as_input)
        tau = ctl.torque(k, q_in, qd_in)
        u, w, h = _st_hand(g["K1"], g["K2"], g["K3"], g["Lambda"], ref.q[k] - q,
                           ref.qd[k] - qd, w, limit, 1.5 * ff[k])
        held += h
        hand = 1.5 * ff[k] + u
        assert np.abs(tau - hand).max() <= 1e-13 * np.abs(hand).max(), (k, tau, hand)
        assert np.abs(ctl.w - w).max() <= 1e-15, k
    assert (held > 0) == (limit < np.inf)


def test_ct_st_smc_is_eq19_on_every_path(robots, law_path):
    """Eq. 19: Γ = M(q)(r̈ + K1 s + K2 abs(s)^½ sign s + w) + C(q, q̇)q̇ + G(q), r̈ = q̈_d + Λė,
    with the model's M, C, G (their own contracts are below and in test_simplified.py); the
    twins here are the inputs' path and the clamp's early return. "clamp" holds w where Γ
    saturates with the increment's sign. Bound 1e-12 of the torque's size (round-off)."""
    aw, limit, as_input = law_path
    model = robots["delta"].simplified
    n = model.kin.n
    kin = model.kin
    q0 = kin.ik(kin.fk(np.full(n, 0.4)))
    ref, e, ed, _ = _law_setup(n, seed=7)
    ref = JointReference(ref.q - 0.4 + q0, ref.qd, ref.qdd)
    g = ST_GAINS
    ctl = CTSTSMC(model, STSMCGains(**g), anti_windup=aw)
    ctl.reset(ref, DT, torque_limit=0.6 if limit < np.inf else limit)  # Γ ~ 1 N m here
    limit = ctl.torque_limit
    w, held = np.zeros(n), 0
    for k in range(N_STEPS):
        q_in, qd_in, q, qd = _measured(ref, e, ed, k, as_input)
        tau = ctl.torque(k, q_in, qd_in)
        ek, edk = ref.q[k] - q, ref.qd[k] - qd
        s = edk + g["Lambda"] * ek
        u = g["K1"] * s + g["K2"] * np.sqrt(np.abs(s)) * np.sign(s) + w
        inc = DT * g["K3"] * np.sign(s)
        M, C, G = model.M(q), model.C(q, qd), model.G(q)
        hand = M @ (ref.qdd[k] + g["Lambda"] * edk + u) + C @ qd + G
        wound = (np.abs(hand) > limit) & (np.sign(inc) == np.sign(hand))
        held += int(wound.sum())
        w = w + np.where(wound, 0.0, inc)
        assert np.abs(tau - hand).max() <= 1e-12 * np.abs(hand).max(), (k, tau, hand)
        assert np.abs(ctl.w - w).max() <= 1e-15, k
    assert (held > 0) == (limit < np.inf)


# -- the kinematics -----------------------------------------------------------------------------

#: How X reaches the kinematics: a float64 (3,) array (the float code) or another form.
X_PATHS = {
    "float64": lambda X: X,
    "list": lambda X: X.tolist(),
    "row": lambda X: X.reshape(1, 3),
}


@pytest.fixture(params=list(X_PATHS))
def x_path(request):
    return X_PATHS[request.param]


def _ik_jacobian(kin, X, h=1e-6):
    """J⁻¹ by central differences of ik (the closed form per leg, independent of J's code):
    error ~ h² q''' ~ 1e-12 plus round-off eps q / h ~ 1e-10 [rad/m]."""
    cols = [(kin.ik(X + h * d) - kin.ik(X - h * d)) / (2.0 * h) for d in np.eye(3)]
    return np.array(cols).T


@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_inverse_jacobian_and_jacobian_are_the_ik_derivative_on_every_path(robots, name, x_path):
    """J⁻¹(q, X) = dq/dX (central differences of ik) and J J⁻¹ = I₃ (Ẋ = J q̇ for the q̇ a
    Cartesian motion gives, any n), X passed as the path passes it. Bound 1e-7 of J⁻¹'s size:
    the differences' error (~1e-10 rad/m of ~5 rad/m)."""
    kin = robots[name].kin
    for q, X in _poses(kin, 12, seed=3):
        want = _ik_jacobian(kin, X)
        scale = np.abs(want).max()
        Jinv = kin.inverse_jacobian(q, x_path(X))
        assert np.abs(Jinv - want).max() <= 1e-7 * scale, (name, X)
        J = kin.jacobian(q, x_path(X))
        assert np.abs(J @ want - np.eye(3)).max() <= 1e-7 * scale * np.abs(J).max()


def test_inverse_jacobian_refuses_exactly_where_the_svd_of_its_rows_is_singular(robots, x_path):
    """Equal arm angles and X_z = -L sin q put every s_i = X + r u_i - E_i in z = 0 (a
    parallel singularity); X_z offset by d moves sigma_min/sigma_max of A = [s_i] off 0. On
    every path J⁻¹ must raise SingularityError iff that ratio (numpy's SVD of the rows written
    here) is below SINGULAR_TOL; the scan crosses the threshold."""
    kin = robots["spider4"].kin
    q = np.full(4, 0.3)
    outcomes = set()
    for d in [0.0, *np.geomspace(1e-10, 1e-2, 33)]:
        X = np.array([0.0, 0.0, -kin.L * np.sin(0.3) + d])
        sv = np.linalg.svd(X + kin.r * kin.u - _elbows(kin, q), compute_uv=False)
        singular = sv[-1] / sv[0] < SINGULAR_TOL
        try:
            kin.inverse_jacobian(q, x_path(X))
            raised = False
        except SingularityError as exc:
            raised = True
            assert "parallel" in str(exc)
        assert raised == singular, (d, sv[-1] / sv[0])
        outcomes.add(raised)
    assert outcomes == {True, False}


@pytest.mark.parametrize("name", ["delta", "spider4"])
@pytest.mark.parametrize("qd_path", ["float64", "list"])
def test_jacobian_and_jdot_are_the_motion_derivatives_on_every_path(robots, name, x_path,
                                                                     qd_path):
    """Along the Cartesian motion X(t) = X + t Ẋ (q(t) = ik(X(t)), q̇ = J⁻¹ Ẋ, consistent for
    any n): Ẋ = J q̇, and J̇ q̇ = Ẍ - J q̈ = -J q̈ with q̈ the second central difference of ik
    (h = 1e-4 s: truncation ~h² q'''' ~ 1e-8, round-off eps q / h² ~ 1e-8 rad/s², of ~1
    rad/s²); for the Delta (J square) also J̇ = dJ/dt, the central difference of J along the
    motion (h = 1e-6 s: round-off eps J / h ~ 1e-10 of J̇ ~ 0.5 /s). Bound 1e-6 of each size."""
    kin = robots[name].kin
    rng = np.random.default_rng(9)
    for q, X in _poses(kin, 8, seed=4):
        Xd = rng.normal(scale=0.5, size=3)
        qd = kin.inverse_jacobian(q, X) @ Xd
        qd_in = qd if qd_path == "float64" else qd.tolist()
        J, Jd = kin.jacobian_and_jdot(q, qd_in, x_path(X))
        assert np.abs(J @ qd - Xd).max() <= 1e-12 * np.abs(Xd).max()
        h = 1e-4
        qdd = (kin.ik(X + h * Xd) - 2.0 * q + kin.ik(X - h * Xd)) / h**2
        want = -J @ qdd
        assert np.abs(Jd @ qd - want).max() <= 1e-6 * np.abs(want).max(), (name, X)
        assert np.abs(want).max() > 0.01  # J̇ q̇ is not negligible here [m/s²]
        if kin.n == 3:
            h = 1e-6
            Jp = kin.jacobian(kin.ik(X + h * Xd), X + h * Xd)
            Jm = kin.jacobian(kin.ik(X - h * Xd), X - h * Xd)
            want = (Jp - Jm) / (2.0 * h)
            assert np.abs(Jd - want).max() <= 1e-6 * np.abs(want).max(), (name, X)


def test_jacobian_and_jdot_refuses_a_joint_velocity_of_the_wrong_size(robots):
    """A q̇ that is not n real numbers is an error naming it, not numpy's broadcasting (the
    former array branch's (n, 3, n) nonsense or a ValueError from einsum); n numbers in any
    nesting are taken, as q is."""
    kin = robots["delta"].kin
    q, X = _poses(kin, 1, seed=4)[0]
    qd = np.array([0.1, -0.2, 0.3])
    J, Jd = kin.jacobian_and_jdot(q, qd, X)
    J2, Jd2 = kin.jacobian_and_jdot(q, qd.reshape(3, 1), X)
    assert np.array_equal(Jd, Jd2) and np.array_equal(J, J2)
    for bad in (np.ones(4), 1.0, "abc", [0.1, None, 0.3]):
        with pytest.raises((KinematicsError, pkm_pin.exceptions.ParameterError), match="qd"):
            kin.jacobian_and_jdot(q, bad, X)


@pytest.mark.parametrize("name", ["delta", "spider4"])
@pytest.mark.parametrize("q_path", ["float64", "list", "column"])
def test_gravity_is_the_gradient_of_the_potential_on_every_path(robots, name, q_path):
    """G(q) = ∂V/∂q with V the model's potential (its own code: fk and the elbows on arrays),
    by central differences along consistent motions: for the SPIDER4 (n = 4) only directions
    q̇ = J⁻¹ Ẋ are motions, so Gᵀ q̇ = dV/dt there; for the Delta G = dV/dq per joint. Also
    through M_C_G, CT-ST-SMC's online call. Bound 1e-6 of G's size: the differences' error
    (h = 1e-6: ~1e-10 J / 1e-6 of V ~ 10 J) ."""
    model = robots[name].simplified
    kin = model.kin
    rng = np.random.default_rng(10)
    h = 1e-6
    form = {"float64": lambda q: q, "list": lambda q: q.tolist(),
            "column": lambda q: q.reshape(-1, 1)}[q_path]
    for q, X in _poses(kin, 6, seed=5):
        G = model.G(form(q))
        G2 = model.M_C_G(form(q), np.zeros(kin.n))[2]
        for _ in range(3):
            Xd = rng.normal(size=3)
            qd = kin.inverse_jacobian(q, X) @ Xd
            dV = (model.potential(kin.ik(X + h * Xd)) - model.potential(kin.ik(X - h * Xd))) \
                / (2.0 * h)
            for g in (G, G2):
                assert abs(g @ qd - dV) <= 1e-6 * np.abs(G).max() * np.abs(qd).max(), name


@pytest.mark.parametrize("how", ["fk", "fk_many"])
@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_fk_closes_every_loop_and_inverts_ik_on_both_codes(robots, name, how):
    """fk (one sample, Python floats) and fk_many (N samples, arrays): X + r u_i is at the
    forearm length l from the elbow E_i written here (every leg), X is the lower assembly
    (below the elbows), and ik(X) gives back q. Bounds 1e-12 m (round-off of a ~0.5 m
    geometry) and 1e-10 rad (ik's arccos near its reach)."""
    kin = robots[name].kin
    qs = np.array([q for q, _ in _poses(kin, 20, seed=6)])
    Xs = np.array([kin.fk(q) for q in qs]) if how == "fk" else kin.fk_many(qs)
    for q, X in zip(qs, Xs, strict=True):
        E = _elbows(kin, q)
        err = np.abs(np.linalg.norm(X + kin.r * kin.u - E, axis=1) - kin.l).max()
        assert err <= 1e-12, err
        assert X[2] < E[:, 2].min()
        assert np.abs(kin.ik(X) - q).max() <= 1e-10


@pytest.mark.parametrize("code", ["arrays", "floats"])
@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_elbows_and_their_derivatives_on_both_codes(robots, name, code):
    """The elbow of the module docstring on both of its codes: ``elbows`` and
    ``elbow_derivatives`` (arrays; ik, rod angles, the potential) and ``_elbows_f`` and
    ``_AB_f``'s E', E'' (floats; fk, J⁻¹, J, J̇, G), against the formula written here and
    central differences of it (h = 1e-5: error ~ h² L / 6 ~ 4e-12 m, round-off eps L / h ~
    1e-11; the second difference's round-off eps L / h² ~ 1e-6). Bounds: 1e-15 m (the same
    arithmetic), 1e-9 and 1e-5 (the differences)."""
    kin = robots[name].kin
    h = 1e-5
    for q, X in _poses(kin, 10, seed=8):
        want = _elbows(kin, q)
        if code == "arrays":
            E = kin.elbows(q)
            d1, d2 = kin.elbow_derivatives(q)
        else:
            E = np.array([e for e, _, _ in kin._elbows_f(q.tolist())])
            _, _, d1, d2 = (np.array(a) for a in kin._AB_f(q, X))
        assert np.abs(E - want).max() <= 1e-15
        fd1 = (_elbows(kin, q + h) - _elbows(kin, q - h)) / (2.0 * h)
        fd2 = (_elbows(kin, q + h) - 2.0 * want + _elbows(kin, q - h)) / h**2
        assert np.abs(d1 - fd1).max() <= 1e-9
        assert np.abs(d2 - fd2).max() <= 1e-5


def _motion(kin, X, Xd, Xdd):
    """q, q̇, q̈ [rad, rad/s, rad/s²] along X(t) = X + t Ẋ + ½ t² Ẍ at t = 0 by central
    differences of ik (h = 1e-4 s: truncation ~h² of q's third and fourth derivatives, ~1e-8
    relative; round-off eps q / h ~ 1e-12 rad/s and eps q / h² ~ 1e-8 rad/s²)."""
    h = 1e-4
    qp = kin.ik(X + h * Xd + 0.5 * h * h * Xdd)
    qm = kin.ik(X - h * Xd + 0.5 * h * h * Xdd)
    q = kin.ik(X)
    return q, (qp - qm) / (2.0 * h), (qp - 2.0 * q + qm) / h**2


def _power_balance(model, X, Xd, Xdd, q, qd, qdd):
    """The simplified model's power: I_arm q̈·q̇ (arms) + m_tp Ẍ·Ẋ (the plate's lumped mass) +
    dV/dt (the potential of eq. 51's point masses, its own code, differentiated along the
    motion, h = 1e-5 s); the inverse dynamics' torque must deliver it: Γ·q̇."""
    kin, h = model.kin, 1e-5
    dV = (model.potential(kin.ik(X + h * Xd + 0.5 * h * h * Xdd))
          - model.potential(kin.ik(X - h * Xd + 0.5 * h * h * Xdd))) / (2.0 * h)
    terms = np.array([model.I_arm * qdd @ qd, model.m_tp * Xdd @ Xd, dV])
    return terms.sum(), np.abs(terms).sum()


@pytest.mark.parametrize("how", ["one", "many"])
@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_inverse_dynamics_delivers_the_models_power_on_both_codes(robots, name, how):
    """Eq. 51's inverse dynamics on its two codes: ``inverse_dynamics`` (one sample, the float
    J, J̇ and G that CT-ST-SMC runs online) and ``inverse_dynamics_many`` (N samples, the array
    code every feedforward of PIDFF and FF-ST-SMC comes from). Along Cartesian motions through
    each pose (q, q̇, q̈ from ik, consistent for any n): Γ·q̇ = I_arm q̈·q̇ + m_tp Ẍ·Ẋ + dV/dt
    (Jᵀ's power is the plate's: q̇ᵀJᵀF = ẊᵀF). Bound 1e-6 of the terms' abs sum (the
    differences' error, ~1e-8 relative, with margin)."""
    model = robots[name].simplified
    kin = model.kin
    rng = np.random.default_rng(14)
    rows = []
    for _, X in _poses(kin, 6, seed=15):
        for _ in range(3):
            Xd, Xdd = rng.normal(scale=0.5, size=3), rng.normal(scale=5.0, size=3)
            rows.append((X, Xd, Xdd, *_motion(kin, X, Xd, Xdd)))
    Q, QD, QDD = (np.array([r[i] for r in rows]) for i in (3, 4, 5))
    if how == "one":
        tau = np.array([model.inverse_dynamics(q, qd, qdd)
                        for q, qd, qdd in zip(Q, QD, QDD, strict=True)])
    else:
        tau = model.inverse_dynamics_many(Q, QD, QDD)
    for (X, Xd, Xdd, q, qd, qdd), t in zip(rows, tau, strict=True):
        want, size = _power_balance(model, X, Xd, Xdd, q, qd, qdd)
        assert abs(t @ qd - want) <= 1e-6 * size, (name, X, t @ qd, want)


@pytest.mark.parametrize("how", ["one", "many"])
@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_joint_motion_is_the_ik_motion_on_both_codes(robots, name, how):
    """joint_motion (one sample) and joint_motion_many (the references' N samples): q = ik(X),
    q̇ and q̈ the derivatives of ik along X(t) = X + t Ẋ + ½ t² Ẍ (central differences). Bounds:
    1e-12 rad for q (the same ik), 1e-6 of q̇'s and q̈'s sizes (the differences' error)."""
    kin = robots[name].kin
    rng = np.random.default_rng(16)
    rows = []
    for _, X in _poses(kin, 10, seed=17):
        Xd, Xdd = rng.normal(scale=0.5, size=3), rng.normal(scale=5.0, size=3)
        rows.append((X, Xd, Xdd))
    if how == "one":
        got = [np.array(a) for a in zip(*(kin.joint_motion(*r) for r in rows), strict=True)]
    else:
        got = kin.joint_motion_many(*(np.array([r[i] for r in rows]) for i in range(3)))
    for k, r in enumerate(rows):
        q, qd, qdd = _motion(kin, *r)
        assert np.abs(got[0][k] - q).max() <= 1e-12
        assert np.abs(got[1][k] - qd).max() <= 1e-6 * np.abs(qd).max()
        assert np.abs(got[2][k] - qdd).max() <= 1e-6 * np.abs(qdd).max()


# -- the SPIDER4's null vector and eq. 52 -------------------------------------------------------

def _cofactor_null(a):
    """The left null vector of a 4 x 3 matrix by determinants (Laplace): c_i = (-1)^i det(a
    without row i), normalised."""
    c = np.array([(-1) ** i * np.linalg.det(np.delete(a, i, axis=0)) for i in range(4)])
    return c / np.linalg.norm(c)


@pytest.fixture(params=["cofactor", "svd"])
def null_path(request, monkeypatch):
    """left_null_space as the path computes it: "svd" forces its SVD fallback on a 4 x 3
    matrix (the cofactor vector's norm read as 0: the fallback's own condition)."""
    if request.param == "cofactor":
        return left_null_space
    fake = types.SimpleNamespace(sqrt=lambda x: 0.0, isfinite=math.isfinite)

    def svd_path(a):
        with monkeypatch.context() as m:
            m.setattr(kin_mod, "math", fake)
            return left_null_space(a)
    return svd_path


def test_left_null_space_is_the_documented_null_vector_on_both_paths(robots, null_path):
    """At SPIDER4 poses: N (4 x 1) with Nᵀ J⁻¹ = 0, unit norm, and the documented sign (the
    cofactor vector's, computed here by determinants); on random 4 x 3 matrices the sign-free
    properties; other shapes (SVD): m - k orthonormal columns of the left null space. Bounds:
    1e-13 of the matrix's size (round-off of a 4 x 3 SVD or 3 x 3 determinants)."""
    kin = robots["spider4"].kin
    for q, X in _poses(kin, 20, seed=11):
        A = kin.inverse_jacobian(q, X)
        N = null_path(A)
        assert N.shape == (4, 1)
        assert np.abs(N.T @ A).max() <= 1e-13 * np.abs(A).max()
        assert np.abs(N[:, 0] - _cofactor_null(A)).max() <= 1e-12
    rng = np.random.default_rng(12)
    for shape in [(4, 3)] * 50 + [(5, 3), (4, 2), (6, 4)] * 5:
        a = rng.normal(size=shape)
        N = null_path(a)
        assert N.shape == (shape[0], shape[0] - shape[1]), shape
        assert np.abs(N.T @ N - np.eye(N.shape[1])).max() <= 1e-13
        assert np.abs(N.T @ a).max() <= 1e-13 * np.abs(a).max()
        if shape == (4, 3):
            assert abs(abs(N[:, 0] @ _cofactor_null(a)) - 1.0) <= 1e-12


@pytest.mark.parametrize("form", ["pinv", "null vector"])
@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_eq52_projection_keeps_the_motion_and_removes_the_internal_torque(robots, form, name):
    """Eq. 52's R = (J_mᵀ)⁺J_mᵀ on its two codes (redundancy_projection; I - N Nᵀ with
    N = left_null_space, the closed loop's form): a symmetric idempotent projector with
    R J⁻¹ = J⁻¹ (the torque that moves the plate is kept) and R c = 0 for the cofactor null
    vector c (the internal torque is removed); the identity for the Delta. Bound 1e-12."""
    kin = robots[name].kin
    for q, X in _poses(kin, 10, seed=13):
        Jinv = kin.inverse_jacobian(q, X)
        n = kin.n
        if form == "pinv":
            R = redundancy_projection(Jinv)
        else:
            N = left_null_space(Jinv)
            R = np.eye(n) - N @ N.T
        assert np.abs(R - R.T).max() <= 1e-12
        assert np.abs(R @ R - R).max() <= 1e-12
        assert np.abs(R @ Jinv - Jinv).max() <= 1e-12 * np.abs(Jinv).max()
        if n == 4:
            assert np.abs(R @ _cofactor_null(Jinv)).max() <= 1e-12
            assert abs(np.trace(R) - 3.0) <= 1e-12
        else:
            assert np.abs(R - np.eye(3)).max() <= 1e-12


@pytest.fixture(params=["kernel", "np.linalg"])
def svd_path(request, monkeypatch):
    """The small-SVD helpers on numpy's LAPACK kernels (this numpy) or on np.linalg.svd (the
    fallback another numpy gets, and any non-finite kernel result)."""
    if request.param == "np.linalg":
        for name in ("_SVD_FULL", "_SVD_REDUCED", "_SVD_VALUES"):
            monkeypatch.setattr(kin_mod, name, None)
    return request.param


def test_small_svd_helpers_are_an_svd_on_both_paths(svd_path):
    """reduced_svd, singular_values and left_singular_vectors (J, J̇'s A⁺ and the parallel
    test once a period) give an SVD: U diag(σ) Vᵀ = a with orthonormal U, V and σ descending
    and nonnegative, σ² the eigenvalues of aᵀa (numpy's eigvalsh: another algorithm), and the
    full U's last columns spanning the left null space. Bound 1e-13 of the matrix's size."""
    rng = np.random.default_rng(18)
    for shape in [(4, 3), (3, 3), (5, 3), (6, 4)]:
        for _ in range(20):
            a = rng.normal(size=shape)
            m, k = shape
            U, sv, Vt = kin_mod.reduced_svd(a)
            assert U.shape == (m, k) and sv.shape == (k,) and Vt.shape == (k, k)
            assert np.abs((U * sv) @ Vt - a).max() <= 1e-13 * np.abs(a).max()
            assert np.abs(U.T @ U - np.eye(k)).max() <= 1e-13
            assert np.abs(Vt @ Vt.T - np.eye(k)).max() <= 1e-13
            assert np.all(np.diff(sv) <= 0) and sv[-1] >= 0
            ev = np.sort(np.linalg.eigvalsh(a.T @ a))[::-1]
            assert np.abs(kin_mod.singular_values(a) ** 2 - ev).max() <= 1e-13 * ev[0]
            Uf = kin_mod.left_singular_vectors(a)
            assert Uf.shape == (m, m)
            assert np.abs(Uf.T @ Uf - np.eye(m)).max() <= 1e-13
            assert np.abs(Uf[:, k:].T @ a).max(initial=0.0) <= 1e-13 * np.abs(a).max()
