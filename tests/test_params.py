"""Parameter files: SI conversion and clear errors naming the key, the value and the range."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from pkm_pin.description.params import load_params, parse_params
from pkm_pin.description.resources import robot_file
from pkm_pin.exceptions import ParameterError


@pytest.fixture
def raw():
    return tomllib.loads(robot_file("delta", "toml").read_text())


def test_canonical_values_are_si(delta_params):
    p = delta_params
    assert p.n_legs == 3
    # deg -> rad is an exact conversion up to rounding of pi/180 (1e-15).
    np.testing.assert_allclose(p.leg_azimuths, np.deg2rad([0, 120, 240]), atol=1e-15)
    assert p.arm_length == 0.240 and p.forearm_length == 0.480
    assert p.gravity.tolist() == [0.0, 0.0, -9.81]
    # Every value carries its source: paper or "assumed: ...".
    assert all(s.startswith(("paper", "assumed:")) for s in p.sources.values())


def test_arm_inertia_tensor_is_physical(delta_params):
    i_long, i_axis, i_norm = delta_params.arm_inertia_com
    # Parallel-axis theorem restores the paper's 0.0015 kg m^2 about the motor axis (identity).
    assert i_axis + delta_params.arm_mass * delta_params.arm_com**2 == pytest.approx(0.0015,
                                                                                     abs=1e-15)
    assert i_long <= i_axis + i_norm and i_axis <= i_long + i_norm


def test_units_are_converted(raw):
    raw["rear_arm"]["length"] = {"value": 240.0, "unit": "mm", "source": "test"}
    raw["forearm"]["mass"] = {"value": 84.0, "unit": "g", "source": "test"}
    p = parse_params(raw)
    assert p.arm_length == pytest.approx(0.240, abs=1e-15)
    assert p.forearm_mass == pytest.approx(0.084, abs=1e-15)


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        ("rear_arm", "mass", -0.1, "must be > 0"),
        ("rear_arm", "mass", "heavy", "must be a finite number"),
        ("forearm", "length", 0.0, "must be > 0"),
        ("base", "n_legs", 2, "integer >= 3"),
        ("plate", "payload_mass", -1.0, "must be >= 0"),
    ],
)
def test_bad_values_name_key_value_and_range(raw, section, key, value, message):
    bad = copy.deepcopy(raw)
    bad[section][key]["value"] = value
    with pytest.raises(ParameterError) as err:
        parse_params(bad, source="delta.toml")
    text = str(err.value)
    assert f"{section}.{key}" in text and repr(value) in text and message in text
    assert "delta.toml" in text


def test_missing_key_is_an_error_not_a_default(raw):
    del raw["plate"]["mass"]
    with pytest.raises(ParameterError, match=r"plate\.mass.*missing"):
        parse_params(raw)


def test_unknown_unit_and_key(raw):
    bad = copy.deepcopy(raw)
    bad["rear_arm"]["length"]["unit"] = "inch"
    with pytest.raises(ParameterError, match=r"rear_arm\.length\.unit.*'inch'.*allowed"):
        parse_params(bad)
    bad = copy.deepcopy(raw)
    bad["plate"]["colour"] = {"value": 1, "unit": "1", "source": "x"}
    with pytest.raises(ParameterError, match=r"plate\.colour.*unknown key"):
        parse_params(bad)


def test_missing_source_is_refused(raw):
    del raw["forearm"]["mass"]["source"]
    with pytest.raises(ParameterError, match="source"):
        parse_params(raw)


def test_inconsistent_inertia_is_refused(raw):
    raw["rear_arm"]["inertia_motor_axis"]["value"] = 1e-4  # below m_r * l_G^2
    with pytest.raises(ParameterError, match="inertia_motor_axis"):
        parse_params(raw)


def test_unreadable_file_names_it(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("this is = = not toml")
    with pytest.raises(ParameterError, match=r"broken\.toml.*not valid TOML"):
        load_params(bad)
