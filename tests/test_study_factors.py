"""Study factors over the gains and the robot's own facts, the sampled designs (latin
hypercube, Sobol) and the global sensitivity of the verdict (SALib)."""

from __future__ import annotations

import numpy as np
import pytest

from pkm_pin.exceptions import ParameterError
from pkm_pin.studies.designs import Factor, sample, sensitivity
from pkm_pin.studies.executor import case_keys, run_cases
from pkm_pin.studies.study import load_study, table_columns


def _study(tmp_path, factors: str, design="one-at-a-time", extra="", controllers='["pidff"]',
           robot="delta"):
    f = tmp_path / "s.toml"
    f.write_text(f"""[study]
name = "s"
robot = "{robot}"
scenarios = [1]
controllers = {controllers}
design = "{design}"
cycles = 1
{extra}
[factors]
{factors}
""", encoding="utf-8")
    return f


@pytest.mark.parametrize(("factors", "message"), [
    ('"setup.friction.colomb" = [0.0]', r"not a key of .*delta\.setup\.toml; did you mean "
                                        r"'setup\.friction\.coulomb'"),
    ('"robot.plate.mas" = [0.3]', r"did you mean 'robot\.plate\.mass'"),
    ('"setup.sensors.velocity_estimator" = [1.0]', r"factors\.setup\.sensors\.velocity_estimator"
                                                   r"' .*= 'lowpass-difference': not a numeric"),
    ('"gains.pidff.Kq" = [1.0]', r"not a gain of pidff; did you mean 'Kp'"),
    ('"gains.ff-st-smc.K1" = [1.0]', r"not a controller of the study"),
    ('"gains.pidff.*" = [0.0]', r"a scale of the gains must be > 0"),
    ('"setup.friction.coulomb" = ["none"]', r"levels of a gain or robot fact must be finite"),
    ('"setup.friction.coulomb" = { range = [0.0, 1.0] }', r"a range needs design"),
])
def test_factor_keys_are_checked_against_the_robot_files(tmp_path, factors, message):
    with pytest.raises(ParameterError, match=message):
        load_study(_study(tmp_path, factors))


def test_overrides_are_in_the_cache_key_and_the_columns(tmp_path):
    st = load_study(_study(tmp_path, '"setup.friction.coulomb" = [0.0, 0.5]\n'
                                     '"robot.plate.mass" = [0.4]'))
    assert [c.overrides for c in st.cases] == [{}, {"setup.friction.coulomb": 0.0},
                                               {"setup.friction.coulomb": 0.5},
                                               {"robot.plate.mass": 0.4}]
    assert len(set(case_keys(st.cases))) == 4
    from pkm_pin.studies.study import _row

    rows = [_row(c, "k") for c in st.cases]
    cols = table_columns(rows)
    assert "setup.friction.coulomb" in cols and "robot.plate.mass" in cols
    assert rows[1]["setup.friction.coulomb"] == 0.0 and "setup.friction.coulomb" not in rows[3]


def test_robot_fact_and_gain_factors_change_the_results_as_physics_says(tmp_path):
    """PIDFF on the Delta's scenario 1 (one cycle). Its feedforward knows no friction, so the
    Coulomb torque is a disturbance its PID rejects only after an error builds: zero Coulomb
    friction lowers RMSE_T and ten times the file's (0.05 -> 0.5 N m) raises it. Scaling every
    gain by 2 (a stiffer loop against the same disturbances) lowers RMSE_T, by 0.5 raises it.
    A heavier plate the model also knows (robot files feed both the plant and the model) moves
    the feedforward's peak up."""
    st = load_study(_study(tmp_path, '"setup.friction.coulomb" = [0.0, 0.5]\n'
                                     '"gains.pidff.*" = [0.5, 2.0]\n"robot.plate.mass" = [0.6]'))
    rows = run_cases(st.cases, workers=0)
    assert [r["status"] for r in rows] == ["ok"] * 6, [r["error"] for r in rows]
    base, c0, c5, g05, g2, _heavy = (r["rmse_T_mm"] for r in rows)
    assert c0 < base < c5
    assert g2 < base < g05
    assert rows[5]["reference_peak_torque_nm"] > rows[0]["reference_peak_torque_nm"]


def test_sampled_designs_are_seeded_and_in_range(tmp_path):
    fs = [Factor("gains.pidff.*", low=0.5, high=2.0, log=True),
          Factor("velocity", levels=("exact", "difference"))]
    a = sample(fs, "latin-hypercube", 8, 3, "x")
    assert a == sample(fs, "latin-hypercube", 8, 3, "x") != sample(fs, "latin-hypercube", 8, 4,
                                                                    "x")
    scales = sorted(p["gains.pidff.*"] for p in a)
    # A latin hypercube puts one point in each of the 8 strata of log(scale).
    strata = np.floor((np.log(scales) - np.log(0.5)) / (np.log(4.0) / 8)).astype(int)
    assert strata.tolist() == list(range(8))
    assert {p["velocity"] for p in a} == {"exact", "difference"}
    assert len(sample(fs, "sobol", 16, 0, "x")) == 16
    with pytest.raises(ParameterError, match=r"'sobol' needs a power of 2"):
        sample(fs, "sobol", 12, 0, "x")
    st = load_study(_study(tmp_path, '"gains.pidff.*" = { range = [0.5, 2.0], log = true }\n'
                                     'velocity = ["exact", "difference"]', design="sobol",
                           extra="samples = 4\nseed = 1\n"))
    assert len(st.cases) == 4 and all("gains.pidff.*" in c.overrides for c in st.cases)


def test_sensitivity_names_the_factor_the_verdict_depends_on():
    """Synthetic rows (no simulation): the improvement of FF-ST-SMC on PIDFF depends on the
    Coulomb friction only; SALib's delta must rank it first, far above the gain scale."""
    fs = [Factor("setup.friction.coulomb", low=0.0, high=12.0),
          Factor("gains.pidff.*", low=0.5, high=2.0)]
    rows = []
    for i, p in enumerate(sample(fs, "latin-hypercube", 256, 0, "x")):
        pid = 1.0 + p["setup.friction.coulomb"]
        ff = 4.0 + 0.5 * p["setup.friction.coulomb"]  # wins above 6 N m of Coulomb friction
        for ctl, v in (("pidff", pid), ("ff-st-smc", ff)):
            rows.append({"label": "1", "controller": ctl, "status": "ok", "rmse_T_mm": v,
                         "key": str(i), **p})
    sens = sensitivity(rows, fs, resamples=10)["1"]  # the intervals are not checked
    assert sens[0]["factor"] == "setup.friction.coulomb" and sens[0]["points"] == 256
    # Measured: 0.70 and 0.13 (10 bootstrap resamples; the inert factor's delta is the
    # estimator's bias at 256 points, ~0.1): a factor 3 between them leaves room for either.
    assert sens[0]["delta"] > 0.3 and sens[1]["delta"] < sens[0]["delta"] / 3
    assert 100 < sens[0]["wins"] < 156  # wins on the half of the range above 6 N m


def test_a_scale_of_every_controllers_gains_multiplies_each_gain(tmp_path):
    """``gains.*`` (issue 21's "the gains' scale" of the SPIDER4 study) is one factor on every
    gain of every controller of the study, multiplying a controller's own ``gains.<c>.*``.
    Expected values: the setup file's Table III gains times the factors, by hand (exact: one
    multiplication of a float by 2.0 or by 2.0 * 0.5)."""
    from pkm_pin.robot import robot_setup
    from pkm_pin.studies.scenarios import _case_files

    setup = robot_setup("delta")
    for ctl in ("pidff", "ff-st-smc"):
        base = setup.gain_table(ctl).values
        _, _, g = _case_files("delta", ctl, None, {"gains.*": 2.0})
        assert g == {k: ([2.0 * x for x in v] if isinstance(v, list) else 2.0 * v)
                     for k, v in base.items()}
    _, _, g = _case_files("delta", "pidff", None, {"gains.*": 2.0, "gains.pidff.*": 0.5})
    assert g == dict(setup.gain_table("pidff").values)  # 2 x 0.5 = 1 exactly
    st = load_study(_study(tmp_path, '"gains.*" = [2.0]', controllers='["pidff", "ff-st-smc"]'))
    assert [c.overrides for c in st.cases] == [{}, {}, {"gains.*": 2.0}, {"gains.*": 2.0}]
    keys = case_keys(st.cases)
    assert len(set(keys)) == 4  # the scale is in the cache key
    with pytest.raises(ParameterError, match=r"a scale of the gains must be > 0"):
        load_study(_study(tmp_path, '"gains.*" = [-1.0]'))


def test_a_gain_scale_under_motor_side_gains_scales_the_converted_gains():
    """The SPIDER4 study's two factors together: ``gains.side = motor`` with ``gains.*``. The
    scaled gains must be the scale times the motor-side file values converted to the joint side
    by the issue's exponents (PIDFF Kp, Kd, Ki x 22^2; FF-ST-SMC K1 x 22^2, K2 x 22^1.5,
    K3 x 22, Lambda as is; CT-ST-SMC K2 / sqrt(22), K3 / 22), written out here by hand. A first
    version scaled the unconverted file values, so every motor-side case with a scale ran
    joint-side gains (caught by the study's own rows: motor-side errors of mm, not um)."""
    from pkm_pin.robot import robot_setup
    from pkm_pin.studies.scenarios import _case_files

    n = 22.0
    by_hand = {"pidff": {"Kp": n ** 2, "Kd": n ** 2, "Ki": n ** 2},
               "ff-st-smc": {"Lambda": 1.0, "K1": n ** 2, "K2": n ** 1.5, "K3": n},
               "ct-st-smc": {"Lambda": 1.0, "K1": 1.0, "K2": n ** -0.5, "K3": 1.0 / n}}
    setup = robot_setup("spider4")
    for ctl, exps in by_hand.items():
        file_values = setup.gain_table(ctl).values
        _, _, g = _case_files("spider4", ctl, None, {"gains.side": "motor", "gains.*": 2.0})
        assert sorted(g) == sorted(exps)
        for k, f in exps.items():
            np.testing.assert_allclose(g[k], 2.0 * np.asarray(file_values[k]) * f, rtol=1e-14,
                                       err_msg=f"{ctl}.{k}")
