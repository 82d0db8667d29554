"""Behaviour tests of pkm_pin.sim written against the survivors of a mutation run
(tools/mutation.sh sim, docs/mutation.md): readings, run files and their messages."""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile

import numpy as np
import pytest

from pkm_pin.exceptions import ParameterError, RunFileError
from pkm_pin.sim.reading import Reading
from pkm_pin.sim.runs import (
    ARRAYS,
    META_SCHEMA_VERSION,
    RunMeta,
    _one_line,
    _regenerate_hint,
    short_repr,
)
from pkm_pin.studies.scenarios import run_case


@pytest.fixture(scope="module")
def tiny_run():
    """A 40-sample closed-loop run (scenario-like, 5 G PIDFF): real meta, real arrays."""
    full = run_case("delta", "pidff", 5.0, 1.59, 0.0, 1)
    return dataclasses.replace(full, **{a: getattr(full, a)[:40] for a in ARRAYS})


# -- readings --------------------------------------------------------------------------------

def test_reading_from_dict_builds_the_reading_and_fills_the_defaults():
    r = Reading.from_dict({"velocity": "exact", "delay": 1})
    assert r == Reading(velocity="exact", delay=1)
    assert Reading.from_dict({}) == Reading()


@pytest.mark.parametrize("data, key, value", [
    ({"velocity": "kalman"}, "case[2].velocity", "kalman"),
    ({"delay": 2}, "case[2].delay", 2),
    ({"speed": 1}, "case[2].speed", 1),
    (["velocity"], "case[2]", ["velocity"])])
def test_reading_from_dict_errors_name_the_key_value_and_source(data, key, value):
    with pytest.raises(ParameterError) as err:
        Reading.from_dict(data, "study.toml", "case[2]")
    e = err.value
    assert (e.key, e.value, e.source) == (key, value, "study.toml")
    assert "allowed" in e.allowed or e.allowed == "must be a table of reading fields"
    # The default key is "reading" and no source.
    with pytest.raises(ParameterError) as err:
        Reading.from_dict(data)
    assert err.value.key == key.replace("case[2]", "reading") and err.value.source is None


def test_reading_from_dict_lists_the_fields_and_the_levels():
    with pytest.raises(ParameterError) as err:
        Reading.from_dict({"speed": 1})
    assert err.value.allowed == f"unknown field: allowed {[f.name for f in dataclasses.fields(Reading)]}"
    with pytest.raises(ParameterError) as err:
        Reading.from_dict({"velocity": "kalman"})
    assert err.value.allowed == ("allowed: ['lowpass-difference', 'difference', 'alpha-beta', "
                                 "'exact']")


def test_reading_changes_and_label_name_what_differs_from_the_default():
    assert Reading().changes() == {} and Reading().label() == "default"
    r = Reading(velocity="exact", delay=1, encoder_noise=2)
    assert r.changes() == {"velocity": "exact", "delay": 1, "encoder_noise": 2.0}
    assert r.label() == "velocity=exact, delay=1, encoder_noise=2.0"  # the fields' order
    # A level equal to the default is no change (0 counts and 0.0 counts: one reading).
    assert Reading(encoder_noise=0, split=None).changes() == {}
    assert Reading(split="1/2").label() == "split=1/2"


def test_reading_split_value():
    assert Reading().split_value(0.37) == 0.37  # None: the setup's
    assert Reading(split="1/2").split_value(0.37) == 0.5
    assert Reading(split="2/3").split_value(0.37) == 2.0 / 3.0


# -- run files -------------------------------------------------------------------------------

def test_short_repr_is_one_line_and_cut_with_an_ellipsis():
    assert short_repr("a\nb\rc") == repr("a\nb\rc")  # repr escapes them already
    assert short_repr(np.array([[1, 2], [3, 4]])) == "array([[1, 2],        [3, 4]])"
    text = "x" * 100
    assert short_repr(text, limit=50) == repr(text)[:47] + "..."
    assert len(short_repr(text, limit=50)) == 50
    assert short_repr("x" * 78) == repr("x" * 78)  # 80 characters: at the limit, kept whole
    assert short_repr("x" * 79) == repr("x" * 79)[:77] + "..."

    class Raw:
        def __repr__(self):
            return "a\rb\nc"

    assert short_repr(Raw()) == "a b c"  # a hostile repr cannot break the one-line message
    assert short_repr(10**5000) == "<int>"  # beyond Python's int-to-str digit limit


def test_one_line_collapses_whitespace_and_cuts_at_200():
    assert _one_line(ValueError("bad\n   value\tthere ")) == "bad value there"
    long = ValueError("word " * 100)
    assert _one_line(long) == ("word " * 100)[:200]


def test_regenerate_hint_is_the_command_that_writes_such_a_run():
    meta = {"robot": "delta", "controller": "pidff", "scenario": {"id": 3}}
    assert _regenerate_hint(meta) == ("pkm-pin simulate delta --controller pidff --scenario 3 "
                                      "--out RUN.npz")
    assert _regenerate_hint({}) == "pkm-pin simulate ROBOT --out RUN.npz"
    # What the old file does not say (or says in another type) is left out.
    assert _regenerate_hint({"robot": "spider4", "controller": 3, "scenario": [3]}) == \
        "pkm-pin simulate spider4 --out RUN.npz"
    assert _regenerate_hint({"robot": "delta", "scenario": {"name": "x"}}) == \
        "pkm-pin simulate delta --out RUN.npz"


def test_run_file_is_a_deterministic_zip_of_npy_arrays(tiny_run):
    """Same run, same bytes, whatever the clock: fixed dates, deflated, mode 0644, plain .npy
    (no pickles), one member per array and the meta."""
    data = tiny_run.to_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        infos = zf.infolist()
        assert [i.filename for i in infos] == ["meta.npy"] + [a + ".npy" for a in ARRAYS]
        for i in infos:
            assert i.date_time == (1980, 1, 1, 0, 0, 0)
            assert i.compress_type == zipfile.ZIP_DEFLATED
            assert i.external_attr >> 16 == 0o644
        for a in ARRAYS:
            arr = np.lib.format.read_array(io.BytesIO(zf.read(a + ".npy")), allow_pickle=False)
            np.testing.assert_array_equal(arr, getattr(tiny_run, a))
        meta = str(np.lib.format.read_array(io.BytesIO(zf.read("meta.npy"))))
    keys = list(json.loads(meta))
    assert keys == sorted(keys) and "format_version" in keys  # stable text whatever the code order
    # Deflated: the 40-sample run is much smaller than its raw arrays.
    raw = sum(getattr(tiny_run, a).nbytes for a in ARRAYS)
    assert len(data) < raw


def test_meta_errors_name_the_file_and_what_is_wrong(tiny_run):
    good = tiny_run.meta.to_dict()
    assert RunMeta.from_dict(good, "f.npz") == tiny_run.meta
    cases = [
        ([1, 2], "f.npz: meta is list, not a JSON object"),
        ({**good, "schema_version": True}, "f.npz: meta schema_version True is not a positive "
                                           "integer"),
        ({**good, "schema_version": 0}, "f.npz: meta schema_version 0 is not a positive integer"),
        ({**good, "schema_version": "1"}, "f.npz: meta schema_version '1' is not a positive "
                                          "integer"),
        ({k: v for k, v in good.items() if k != "schema_version"},
         "f.npz: meta schema_version None is not a positive integer"),
        ({**good, "schema_version": META_SCHEMA_VERSION + 1},
         f"f.npz: meta schema version {META_SCHEMA_VERSION + 1} is newer than the one this "
         f"pkm_pin reads ({META_SCHEMA_VERSION})"),
        ({k: v for k, v in good.items() if k != "robot"}, "f.npz: meta lacks ['robot']"),
        ({**good, "robot": "a b"}, "f.npz: meta 'robot' = 'a b': must be a string matching"),
        ({**good, "controller": 7}, "f.npz: meta 'controller' = 7: must be a string matching"),
    ]
    for data, message in cases:
        with pytest.raises(RunFileError) as err:
            RunMeta.from_dict(data, "f.npz")
        assert str(err.value).startswith(message), (str(err.value), message)
    # A field added in a later format ("reading") may be absent: an older file loads.
    old = {k: v for k, v in good.items() if k != "reading"}
    assert RunMeta.from_dict(old, "f.npz").reading is None


def test_run_errors_name_the_file_the_array_and_the_shape(tiny_run):
    where = "r.npz"
    with pytest.raises(RunFileError, match=r"^r\.npz: meta is dict, not a RunMeta$"):
        dataclasses.replace(tiny_run, meta={}).validate(where)
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=tiny_run.q.astype(complex)).validate(where)
    assert str(err.value) == ("r.npz: array 'q' has dtype complex128: must be real numbers "
                              "(float or int)")
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=list(tiny_run.q)).validate(where)
    assert str(err.value) == "r.npz: array 'q' has dtype list: must be real numbers (float or int)"
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=tiny_run.q[:, 0]).validate(where)
    assert str(err.value) == "r.npz: array 'q' has shape (40,): must be (N, n)"
    # The run's own name when no file is given.
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=tiny_run.q[:, 0]).validate()
    assert str(err.value).startswith(f"{tiny_run.where}: array 'q'")
    bad_meta = dataclasses.replace(tiny_run.meta, robot="a b")
    with pytest.raises(RunFileError, match=r"^r\.npz: meta 'robot' = 'a b'"):
        dataclasses.replace(tiny_run, meta=bad_meta).validate(where)
    tiny_run.validate(where)  # and the run itself is valid


def _cut(run, n):
    """The run's first n samples (every array)."""
    return dataclasses.replace(run, **{a: getattr(run, a)[:n] for a in ARRAYS})


def test_run_sample_count_widths_and_times_are_checked(tiny_run):
    where = "r.npz"
    _cut(tiny_run, 1).validate(where)  # one sample is a run
    with pytest.raises(RunFileError) as err:
        _cut(tiny_run, 0).validate(where)
    assert str(err.value) == "r.npz: the run has no samples (t has shape (0,))"
    with pytest.raises(RunFileError) as err:  # a 3-actuator Delta has no internal torque
        dataclasses.replace(tiny_run, tau_internal=np.zeros((40, 2))).validate(where)
    assert str(err.value) == ("r.npz: array 'tau_internal' has width 2: must be n - 3 = 0 (the "
                              "degree of actuation redundancy)")
    with pytest.raises(RunFileError) as err:  # no rods
        dataclasses.replace(tiny_run, rod_force=np.zeros((40, 0)),
                            rod_force_internal=np.zeros((40, 0))).validate(where)
    assert str(err.value) == "r.npz: arrays of width k = 0: need at least 1"
    dataclasses.replace(tiny_run, rod_force=np.zeros((40, 1)),
                        rod_force_internal=np.zeros((40, 1))).validate(where)  # one rod is fine
    t = tiny_run.t.copy()
    t[5] = np.nan
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, t=t).validate(where)
    assert str(err.value) == ("r.npz: array 't' has non-finite values: sample times must be "
                              "finite")
    two = _cut(tiny_run, 2)
    with pytest.raises(RunFileError) as err:  # two samples, the second not later
        dataclasses.replace(two, t=np.array([0.001, 0.001])).validate(where)
    assert str(err.value) == ("r.npz: array 't' is not strictly increasing (t[0] = 0.001, "
                              "t[1] = 0.001)")
    with pytest.raises(RunFileError) as err:  # a mismatch of a named width
        dataclasses.replace(tiny_run, qd=tiny_run.qd[:, :2]).validate(where)
    assert str(err.value) == ("r.npz: array 'qd' has shape (40, 2): must be (N, n) with "
                              "{'N': 40, 'n': 3} (from the arrays before it)")


def test_run_plot_writes_tracking_and_torques(tiny_run, tmp_path):
    """Run.plot is ui.plots.plot_run: two PNGs named after the path, this run and the others."""
    tiny_run.plot(tmp_path / "run", others=[tiny_run])
    for name in ("run_tracking.png", "run_torques.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG", name
    alone, _ = tiny_run.plot()
    both, _ = tiny_run.plot(others=[tiny_run])
    n_alone = sum(len(ax.lines) for ax in alone.axes)
    assert n_alone > 0 and sum(len(ax.lines) for ax in both.axes) == 2 * n_alone
    import matplotlib.pyplot as plt

    plt.close("all")


# -- the closed loop ---------------------------------------------------------------------------

def _short(robot_name="delta", k=40, **kwargs):
    """simulate() of PIDFF over the first k samples of the 2.5 G cycle, with friction."""
    import pkm_pin
    from pkm_pin.control import controller_for
    from pkm_pin.models.simplified import SimplifiedModel
    from pkm_pin.reference.trajectory import pick_and_place
    from pkm_pin.robot import setup_friction
    from pkm_pin.sim.closed_loop import simulate

    plain = pkm_pin.load_robot(robot_name)
    robot = pkm_pin.load_robot(robot_name, friction=setup_friction(plain.setup))
    model = SimplifiedModel(robot.params, robot.kin)
    setup = plain.setup
    if setup.picks is not None:
        tr = pick_and_place(2.5, 1.5, setup).discretize(setup.control_period, robot)
    else:  # SPIDER4: its first scenario (a G-code program)
        from pkm_pin.studies.scenarios import scenario_plan

        tr = scenario_plan(robot, setup, setup.scenarios[1]).discretize(setup.control_period)
        tr = tr.head(k).to_joint_space(robot)
    ctl = controller_for(robot, "pidff", model)
    return robot, ctl, tr.head(k), simulate(robot, ctl, tr.head(k), **kwargs)


@pytest.fixture
def delta_short():
    # Function scope on purpose: mutmut credits a function to the tests that call it, and a
    # module fixture's simulate() call only to the first test using it (docs/mutation.md).
    calls = []
    robot, ctl, tr, run = _short(progress=lambda done, total: calls.append((done, total)),
                                 scenario={"id": 99})
    return robot, ctl, tr, run, calls


def test_simulate_records_the_state_the_measurement_and_the_reference(delta_short):
    robot, _, tr, run, calls = delta_short
    assert calls == [(k, 40) for k in range(1, 41)]  # after each period
    np.testing.assert_array_equal(run.t, tr.t)
    np.testing.assert_array_equal(run.q_d, tr.q)
    np.testing.assert_array_equal(run.qd_d, tr.qd)
    np.testing.assert_array_equal(run.X_d, tr.X)
    # Starts at the reference, at rest on its loops.
    np.testing.assert_allclose(run.q[0], tr.q[0], atol=1e-12)
    for k in (0, 17, 39):
        q_tree = run.q_tree[k]
        # The recorded plate position is the tree's, the residual the tree's closure error.
        np.testing.assert_allclose(run.X[k], robot.plate_pose(q_tree).translation, atol=1e-15)
        assert run.residual[k] == pytest.approx(robot.mechanism.residual_norm(q_tree),
                                                abs=1e-15)
        # The measured Cartesian position is the FK of the measured angles (eq. 53's X).
        np.testing.assert_allclose(run.X_meas[k], robot.kin.fk(run.q_meas[k]), atol=1e-9)
    # Quantised measurement: the 2^17-count encoder of the setup rounds the true angle.
    from pkm_pin.control.sensors import SensorModel

    res = SensorModel.from_setup(robot.setup).resolution
    assert np.abs(run.q_meas - run.q).max() <= res / 2 + 1e-12
    assert np.abs(run.q_meas - run.q).max() > 0
    assert np.all(run.rod_force_internal == 0) and run.tau_internal.shape == (40, 0)
    assert np.all(np.isfinite(run.rod_force)) and run.rod_force.shape == (40, 6)


def test_simulate_records_what_ran_in_the_metadata(delta_short):
    robot, ctl, tr, run, _ = delta_short
    m = run.meta
    assert (m.robot, m.controller, m.scenario) == ("delta", "pidff", {"id": 99})
    assert m.gains == ctl.gains.to_dict() and m.control_period_s == pytest.approx(1e-3)
    assert m.controller_model == {"split": ctl.model.split, "payload_kg": ctl.model.payload}
    f = robot.plant.friction
    assert m.friction == {"viscous": f.viscous.tolist(), "coulomb": f.coulomb.tolist(),
                          "smoothing": f.smoothing}
    assert m.plant == {"max_step_s": robot.plant.max_step,
                       "residual_bound_m": robot.plant.residual_bound,
                       "integrator": robot.plant.integrator}
    assert m.torque_limit == robot.params.torque_limit and not m.redundancy_projection
    assert m.reference_peak_torque_nm == pytest.approx(np.max(np.abs(ctl.ff)), rel=1e-15)
    assert m.replay == {"scene_offset_m": robot.setup.scene_offset.tolist(),
                        "camera_position_m": robot.setup.camera_position.tolist()}
    assert m.sensors == m.sensors | {"seed": m.seeds["sensors"]}
    assert m.complete and m.error is None and m.reading == Reading().to_dict()
    assert m.trajectory == tr.spec and m.payload_kg == robot.payload
    assert m.robot_params["name"] == robot.params.name
    assert {"sources", "file", "compliance"}.isdisjoint(m.robot_params)
    assert m.versions["pkm-pin"] and m.versions["pin"] and m.versions["numpy"]


def test_simulate_torque_limit_argument_and_reading(delta_short):
    _, _, _, ref_run, _ = delta_short
    *_, run = _short(torque_limit=0.5)
    assert np.abs(run.tau).max() == pytest.approx(0.5)  # saturated at the given limit
    assert run.meta.torque_limit == 0.5
    *_, free = _short(reading=Reading(torque_limit="unlimited"))
    assert free.meta.torque_limit == np.inf
    np.testing.assert_array_equal(free.tau, ref_run.tau)  # 2.5 G: never at the 23 N m limit
    *_, delayed = _short(reading=Reading(delay=1))
    np.testing.assert_array_equal(delayed.tau[0], delayed.tau[1])  # Γ_0 also on [t_0, t_1)


def test_simulate_refuses_bad_arguments():
    import pkm_pin
    from pkm_pin.control import controller_for
    from pkm_pin.reference.trajectory import pick_and_place
    from pkm_pin.sim.closed_loop import simulate

    robot = pkm_pin.load_robot("delta")
    tr = pick_and_place(2.5, 1.5, robot.setup).discretize(1e-3, robot)
    ctl = controller_for(robot, "pidff")
    with pytest.raises(ParameterError) as err:
        one = tr.head(2)
        simulate(robot, ctl, dataclasses.replace(one, **{a: getattr(one, a)[:1] for a in (
            "t", "X", "Xd", "Xdd", "Xddd", "q", "qd", "qdd")}))
    assert (err.value.key, err.value.value) == ("trajectory", 1)
    with pytest.raises(ParameterError) as err:
        simulate(robot, ctl, tr.head(5), reading={"delay": 1})
    assert (err.value.key, err.value.value) == ("reading", "dict")
    assert err.value.allowed == "needs a pkm_pin.sim.Reading"
    with pytest.raises(ParameterError) as err:
        simulate(robot, ctl, tr.head(5), project_redundancy=True)
    assert (err.value.key, err.value.value) == ("project_redundancy", True)
    assert err.value.allowed == "needs actuation redundancy: delta has 3 actuators for 3 DOF"


def test_simulate_stops_at_a_non_finite_torque_and_names_it():
    import pkm_pin
    from pkm_pin.control import controller_for
    from pkm_pin.reference.trajectory import pick_and_place
    from pkm_pin.sim.closed_loop import simulate

    robot = pkm_pin.load_robot("delta")
    tr = pick_and_place(2.5, 1.5, robot.setup).discretize(1e-3, robot)
    ctl = controller_for(robot, "pidff")
    law = ctl.torque
    ctl.torque = lambda k, q, qd: law(k, q, qd) * (np.nan if k == 7 else 1.0)
    run = simulate(robot, ctl, tr.head(20))
    assert not run.complete and len(run.t) == 7  # samples 0..6 recorded
    assert run.meta.error.startswith("controller pidff returned a non-finite torque [nan, nan, "
                                     "nan] N m at t = 0.007000 s")


@pytest.mark.parametrize("project", [True, False])
def test_simulate_on_the_redundant_spider4_records_the_internal_torque(project):
    """SPIDER4 (4 actuators, 3 DOF): the applied torque's internal part is N^T Γ (N: null space
    of A^T at the measured pose), ~0 once eq. 52 projected it, and not otherwise; the rod
    forces it alone causes vanish with it."""
    robot, _, _, run = _short("spider4", k=20, project_redundancy=project)
    assert run.meta.redundancy_projection is project
    assert run.tau_internal.shape == (20, 1)
    for k in (0, 10, 19):
        # Quantised angles do not close 4 loops exactly: the FK at the measured-angle tolerance.
        from pkm_pin.models.kinematics import MEASURED_FK_TOL

        np.testing.assert_allclose(run.X_meas[k], robot.kin.fk(run.q_meas[k], tol=MEASURED_FK_TOL),
                                   atol=1e-12)
        N = robot.internal_basis(run.q_meas[k], run.X_meas[k])
        # Same null space, its basis vector's sign is the SVD's choice.
        assert abs(run.tau_internal[k, 0]) == pytest.approx(abs(N[:, 0] @ run.tau[k]), abs=1e-9)
    internal = np.abs(run.tau_internal).max()
    if project:
        # Eq. 52 leaves round-off: 5e-14 N m measured at |Γ| ~ 110 N m; the rod forces 3.5e-7 N
        # (the constrained solve's proximal mu = 1e-8 on 1e2-N forces). Bounds ~1e4 x / 3 x.
        assert internal < 1e-9 and np.abs(run.rod_force_internal).max() < 1e-6
    else:
        # PIDFF's independent joint loops fight each other through the redundant fourth leg:
        # 32 N m and 29 N measured; bounds at a tenth of that (an absent or mis-signed
        # decomposition gives 0 or round-off).
        assert internal > 3.0 and np.abs(run.rod_force_internal).max() > 3.0
        # At t = 0 the plant is at rest: the internal rod forces are the rod forces minus those
        # of the torque without its internal part (N N^T Γ, whatever the sign of N).
        N = robot.internal_basis(run.q_meas[0], run.X_meas[0])
        external = run.tau[0] - N @ (N.T @ run.tau[0])
        rest = np.zeros(robot.plant.model.nv)
        np.testing.assert_allclose(
            run.rod_force_internal[0],
            run.rod_force[0] - robot.rod_forces(run.q_tree[0], rest, external),
            atol=1e-6 * np.abs(run.rod_force[0]).max())


#: (field, bad value, the message's tail) for each check of RunMeta.validate.
META_CASES = [
    *[(key, [1], "must be a JSON object") for key in (
        "robot_params", "gains", "controller_model", "trajectory", "sensors", "seeds", "plant",
        "versions")],
    *[(key, [1], "must be a JSON object or null") for key in (
        "scenario", "friction", "replay", "reading")],
    ("redundancy_projection", 1, "must be true or false"),
    ("complete", "yes", "must be true or false"),
    ("error", 5, "must be a string or null"),
    ("torque_limit", 0.0, "must be a number > 0 [N m] (inf: no saturation)"),
    ("torque_limit", True, "must be a number > 0 [N m] (inf: no saturation)"),
    ("torque_limit", 10**400, "must be a number > 0 [N m] (inf: no saturation)"),
    ("control_period_s", float("inf"), "must be a finite number > 0 [s]"),
    ("control_period_s", 0, "must be a finite number > 0 [s]"),
    ("payload_kg", -0.1, "must be a finite number >= 0 [kg]"),
    ("payload_kg", float("nan"), "must be a finite number >= 0 [kg]"),
    ("reference_peak_torque_nm", -1.0, "must be a number >= 0 [N m] or NaN (none)"),
]


@pytest.mark.parametrize("key, value, allowed", META_CASES)
def test_each_meta_check_names_its_key_value_and_rule(tiny_run, key, value, allowed):
    meta = dataclasses.replace(tiny_run.meta, **{key: value})
    with pytest.raises(RunFileError) as err:
        meta.validate("f.npz")
    assert str(err.value) == f"f.npz: meta '{key}' = {short_repr(value)}: {allowed}"


def test_meta_nested_checks_and_what_they_accept(tiny_run):
    m = tiny_run.meta
    ok = [{"torque_limit": float("inf")}, {"torque_limit": 0.5},
          {"reference_peak_torque_nm": float("nan")}, {"reference_peak_torque_nm": 0.0},
          {"payload_kg": 0}, {"scenario": {"id": 3}}, {"scenario": {"id": "sc-1"}},
          {"scenario": None}, {"friction": None}, {"replay": None}, {"error": "diverged"},
          {"robot_params": {k: v for k, v in m.robot_params.items() if k != "name"}}]
    for change in ok:
        dataclasses.replace(m, **change).validate("f.npz")
    bad = [
        ({"robot_params": {**m.robot_params, "name": "a b"}}, "robot_params.name", "a b",
         r"must be a string matching ^[A-Za-z0-9_.+-]{1,64}$"),
        ({"scenario": {"id": True}}, "scenario.id", True,
         r"must be an integer or match ^[A-Za-z0-9_.+-]{1,64}$"),
        ({"scenario": {"id": 10**9}}, "scenario.id", 10**9,
         r"must be an integer or match ^[A-Za-z0-9_.+-]{1,64}$"),
        ({"replay": {"scene_offset_m": [0.0, 0.0], "camera_position_m": [1.0, 1.0, 1.0]}},
         "replay.scene_offset_m", [0.0, 0.0], "must be a list of 3 finite numbers [m]"),
        ({"replay": {"scene_offset_m": [0.0, 0.0, 0.0], "camera_position_m": [1.0, 1.0, "1"]}},
         "replay.camera_position_m", [1.0, 1.0, "1"], "must be a list of 3 finite numbers [m]"),
        ({"replay": {"scene_offset_m": [0.0, 0.0, float("nan")],
                     "camera_position_m": [1.0, 1.0, 1.0]}},
         "replay.scene_offset_m", [0.0, 0.0, float("nan")],
         "must be a list of 3 finite numbers [m]"),
    ]
    for change, key, value, allowed in bad:
        with pytest.raises(RunFileError) as err:
            dataclasses.replace(m, **change).validate("f.npz")
        assert str(err.value) == f"f.npz: meta '{key}' = {short_repr(value)}: {allowed}"
    # The default name of the file in a meta message is "run".
    with pytest.raises(RunFileError, match=r"^run: meta 'error'"):
        dataclasses.replace(m, error=5).validate()


def test_every_metric_on_a_hand_built_run(tiny_run):
    """Each figure of Run.metrics against its definition, on 4 samples whose errors, torques
    and forces are set by hand (measured angles non-zero, so e = q_d - q_meas is not q_d +
    q_meas)."""
    n = 4
    run = _cut(tiny_run, n)
    q_meas = np.full((n, 3), 0.3)
    ej = np.deg2rad([[1.0, 0, 0], [0, 0, -2.0], [0, 0, 0], [0, 0, 0]])
    tau = np.array([[1.0, -2.0, 0.5], [0.0, 0.0, 23.0], [-3.0, 0.0, 0.0], [0.0, 0.25, -23.0]])
    rod = np.array([[1.0, -5.0, 0, 0, 0, 0], [0, 2.0, 0, 0, 0, 0], [0] * 6, [0] * 6])
    meta = dataclasses.replace(run.meta, torque_limit=23.0, control_period_s=1e-3,
                               trajectory={**run.meta.trajectory, "n_cycles": 2})
    run = dataclasses.replace(run, q_meas=q_meas, q_d=q_meas + ej, tau=tau, rod_force=rod,
                              rod_force_internal=0.5 * rod, meta=meta)
    m = run.metrics()
    assert m.rmse_J_deg == pytest.approx(np.sqrt((1 + 4) / 4), rel=1e-12)
    assert m.max_J_deg == pytest.approx(2.0, rel=1e-12)
    E = 1 + 2 + 0.5 + 23 + 3 + 0.25 + 23
    assert m.E_tau == pytest.approx(E, rel=1e-12)
    assert m.E_tau_per_cycle == pytest.approx(E / 2, rel=1e-12)
    assert m.E_tau_per_s == pytest.approx(E / (4 * 1e-3), rel=1e-12)
    # Total variation over time (rows), not across joints.
    assert m.tv_tau == pytest.approx(np.sum(np.abs(np.diff(tau, axis=0))), rel=1e-12)
    assert m.saturated_fraction == 0.5  # rows 1 and 3 reach the 23 N m limit
    assert m.rod_force_max == 5.0
    assert m.internal_rod_force_rms == pytest.approx(np.sqrt(np.mean((0.5 * rod) ** 2)), rel=1e-12)
    assert m.internal_rod_force_max == 2.5
    # Without the number of cycles, the per-cycle figure is not a number.
    no_cycles = dataclasses.replace(run, meta=dataclasses.replace(meta, trajectory={}))
    assert np.isnan(no_cycles.metrics().E_tau_per_cycle)
    # Just below the limit is not saturated (the 1e-12 relative margin is for round-off).
    below = dataclasses.replace(run, tau=np.where(np.abs(tau) == 23.0, np.sign(tau) * 22.99, tau))
    assert below.metrics().saturated_fraction == 0.0


def test_reading_refuses_a_boolean_noise():
    with pytest.raises(ParameterError) as err:
        Reading(encoder_noise=True)
    assert (err.value.key, err.value.value) == ("reading.encoder_noise", True)


def test_simulate_without_sensors_needs_the_setup_file(delta_params):
    import pkm_pin
    from pkm_pin.control import controller_for
    from pkm_pin.reference.trajectory import pick_and_place
    from pkm_pin.sim.closed_loop import simulate

    delta = pkm_pin.load_robot("delta")
    bare = pkm_pin.load_robot(params=delta_params)  # parameters only: no setup file
    tr = pick_and_place(2.5, 1.5, delta.setup).discretize(1e-3, bare).head(5)
    with pytest.raises(ParameterError) as err:
        simulate(bare, controller_for(delta, "pidff"), tr)
    assert err.value.allowed.startswith("the default sensor model needs the robot's setup file")


# -- session 7: the survivors of the seed-6 sample with test_closed_loop_robots.py selected ------

class _Raises:
    """A user's controller (a plain class outside pkm_pin) whose reset or torque raises."""

    def __init__(self, where):
        self.where = where

    def reset(self, ctx):
        if self.where == "reset":
            raise RuntimeError("boom in reset")

    def torque(self, k, q, qd):
        if self.where == "torque":
            raise ValueError("boom in torque")
        return ["x"] + ["0"] * (len(q) - 1)  # not numbers: the third refusal


def _delta_head(n=5):
    import pkm_pin
    from pkm_pin.reference.trajectory import pick_and_place

    robot = pkm_pin.load_robot("delta")
    return robot, pick_and_place(2.5, 1.5, robot.setup).discretize(1e-3, robot).head(n)


@pytest.mark.parametrize("where, call, why", [
    ("reset", "reset(ctx)", "RuntimeError: boom in reset"),
    ("torque", "torque(0, q, qd) at t = 0.000000 s", "ValueError: boom in torque")])
def test_simulate_names_the_user_controller_that_raises(where, call, why):
    # ControllerError's contract (exceptions.py): one line "controller <name> (<module>:<Class>):
    # <call> raised <type>: <message>"; the time is the first sample's, 0 s.
    from pkm_pin.exceptions import ControllerError
    from pkm_pin.sim.closed_loop import simulate

    robot, tr = _delta_head()
    with pytest.raises(ControllerError) as err:
        simulate(robot, _Raises(where), tr)
    who = f"_Raises ({_Raises.__module__}:_Raises)"
    assert (err.value.who, err.value.call) == (who, call)
    assert str(err.value) == f"controller {who}: {call} raised {why}"


def test_simulate_of_a_time_shifted_reference_is_the_same_loop():
    # The loop runs at the period t[1] - t[0] and indexes samples: a reference that starts at
    # 0.5 s instead of 0 gives the same states sample for sample (nothing depends on t itself).
    from pkm_pin.control import controller_for
    from pkm_pin.sim.closed_loop import simulate

    robot, tr = _delta_head(30)
    shifted = dataclasses.replace(tr, t=tr.t + 0.5)
    a = simulate(robot, controller_for(robot, "pidff"), tr)
    b = simulate(robot, controller_for(robot, "pidff"), shifted)
    assert b.complete
    np.testing.assert_array_equal(b.t, tr.t + 0.5)
    # 0.5 + k ms is not exactly representable: the period differs from 1 ms by ~1e-16 s, which
    # moves the states by round-off only (measured: 5.6e-17 rad at most; 1e-12 rad is room).
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)


def test_simulate_records_its_wall_time():
    # Run.wall_time_s: the run's measured duration; nan is the "not measured" default.
    from pkm_pin.control import controller_for
    from pkm_pin.sim.closed_loop import simulate

    robot, tr = _delta_head()
    run = simulate(robot, controller_for(robot, "pidff"), tr)
    assert np.isfinite(run.wall_time_s) and run.wall_time_s > 0


def test_run_load_names_the_unknown_entries(tiny_run, tmp_path):
    # A run file with a member the format does not hold is refused naming that member.
    path = tiny_run.save(tmp_path / "r.npz")
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("junk.npy", b"")
    with pytest.raises(RunFileError) as err:
        type(tiny_run).load(path)
    assert "unknown entries ['junk']" in str(err.value)


def test_run_plot_passes_the_legend_label_on(tiny_run, monkeypatch):
    # Run.plot is plot_run(self, path, others, label): the user's label reaches the figure.
    import pkm_pin.ui.plots as plots

    seen = []
    monkeypatch.setattr(plots, "plot_run", lambda *args: seen.append(args) or "figs")
    assert tiny_run.plot("p.png", [tiny_run], "mine") == "figs"
    assert seen == [(tiny_run, "p.png", [tiny_run], "mine")]


def test_generic_track_refuses_an_uneven_period_and_names_a_non_numeric_torque():
    # sim/generic_loop.track: t must be evenly spaced (key reference.t); a torque that is not
    # numbers is one ParameterError line, as in simulate().
    from pkm_pin.robot import load_closed_loop
    from pkm_pin.sim.generic_loop import track

    robot = load_closed_loop(pkm_pin_urdf() / "collection" / "gepetto" / "5bar_linkage_iso3d"
                             / "robot.urdf")
    z = np.zeros((4, robot.n))
    with pytest.raises(ParameterError) as err:
        track(robot, _Raises("strings"), np.array([0.0, 1e-3, 3e-3, 4e-3]), z, z, z)
    assert (err.value.key, err.value.value) == ("reference.t", "not evenly spaced")
    with pytest.raises(ParameterError) as err:  # control.base.controller_torque's refusal
        track(robot, _Raises("strings"), np.arange(4) * 1e-3, z, z, z)
    assert err.value.value == "['x', '0']" and "of real numbers" in str(err.value)


def test_simulate_refuses_a_torque_of_strings_in_one_line():
    # A torque that is not real numbers is a ParameterError naming the controller, the call and
    # the value (controller_torque), not numpy's ValueError from inside the loop.
    from pkm_pin.sim.closed_loop import simulate

    robot, tr = _delta_head()
    with pytest.raises(ParameterError) as err:
        simulate(robot, _Raises("strings"), tr)
    assert err.value.value == "['x', '0', '0']"
    assert str(err.value).endswith("must return an array of shape (3,) of real numbers [N m]")


def pkm_pin_urdf():
    from pathlib import Path

    return Path(__file__).resolve().parent.parent / "urdf"
