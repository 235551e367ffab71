"""PlantParams: one definition of every physical parameter, validated."""
import pytest

from cosim.errors import InputError
from cosim.plant import PlantParams, QuattroPlant


def test_defaults_are_si_and_the_step_is_whole_nanoseconds():
    p = PlantParams()
    assert p.timestep_s == 0.0005 and p.step_ns == 500_000
    assert QuattroPlant(params=p).step_ns == 500_000


def test_from_mapping_overrides_and_coerces():
    p = PlantParams.from_mapping({"timestep_s": 0.001, "arm_mass_kg": 1})
    assert p.timestep_s == 0.001 and p.arm_mass_kg == 1.0 and isinstance(p.arm_mass_kg, float)
    assert PlantParams.coerce(None) == PlantParams()
    assert PlantParams.coerce({"rod_mass_kg": 0.2}).rod_mass_kg == 0.2


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(InputError) as err:
        PlantParams.from_mapping({"timestep": 0.001, "arm_mass": 1.0})
    text = str(err.value)
    assert "['arm_mass', 'timestep']" in text and "timestep_s" in text and "servo_ki_Nm" in text
    with pytest.raises(InputError, match="valid"):
        QuattroPlant(params={"nonsense": 1})


@pytest.mark.parametrize("value", [0.0, -0.0005, float("nan"), float("inf"), "fast", True])
def test_non_positive_or_non_numeric_timestep(value):
    with pytest.raises(InputError, match="timestep_s"):
        PlantParams(timestep_s=value)


def test_timestep_must_be_whole_nanoseconds():
    with pytest.raises(InputError, match="nanoseconds"):
        PlantParams(timestep_s=1e-10 / 3)


@pytest.mark.parametrize("name, value", [("integrator", "RK4"), ("solver_iterations", 0),
                                         ("eq_solref", (0.001,)), ("servo_kv_Nms", -1.0),
                                         ("arm_mass_kg", 0.0)])
def test_other_bad_values(name, value):
    with pytest.raises(InputError, match=name):
        PlantParams.from_mapping({name: value})
