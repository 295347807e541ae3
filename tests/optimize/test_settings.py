import pytest

from worker.optimize import OptimizerSettings, SettingsError


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("popsize", 1),
        ("popsize", 4.5),
        ("sigma0", 0.0),
        ("sigma0", float("nan")),
        ("seed", -1),
        ("seed", True),
        ("max_generations", 0),
        ("tolfun", -1.0),
        ("tolx", float("inf")),
        ("stagnation_generations", 0),
        ("time_budget_s", 0),
        ("time_budget_s", -5.0),
    ],
)
def test_bad_setting_is_refused_naming_the_field(field, value):
    with pytest.raises(SettingsError, match=rf"^{field}:"):
        OptimizerSettings(**{field: value})


def test_round_trip_and_unknown_keys():
    settings = OptimizerSettings(popsize=8, sigma0=0.2, seed=7, time_budget_s=60.0)
    assert OptimizerSettings.from_dict(settings.to_dict()) == settings
    with pytest.raises(SettingsError, match="^lambda:"):
        OptimizerSettings.from_dict({"lambda": 3})
