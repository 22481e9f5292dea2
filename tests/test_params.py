import dataclasses

import pytest

from drfctl.errors import ProfileError
from drfctl.params import SCALING_RULES, ScalingParams
from drfctl.profiles import check_scaling


def test_every_parameter_has_a_rule_and_the_defaults_keep_it():
    fields = [f.name for f in dataclasses.fields(ScalingParams)]
    assert list(SCALING_RULES) == fields
    defaults = ScalingParams()
    for key, rule in SCALING_RULES.items():
        value = getattr(defaults, key)
        assert not rule.positive or value > 0, key
        assert not rule.nonnegative or value >= 0, key
        assert not rule.integer or isinstance(value, int), key
    assert check_scaling("defaults", defaults.as_dict()) == defaults


@pytest.mark.parametrize(
    ("key", "value", "reason"),
    [("T", 0.0, "must be > 0"), ("Q_rot", -1.0, "must be >= 0"), ("Ff", 2.5, "whole number")],
)
def test_a_value_outside_its_rule_is_refused(key, value, reason):
    with pytest.raises(ProfileError) as info:
        check_scaling("src", {key: value})
    assert (info.value.source, info.value.key) == ("src", key) and reason in info.value.reason
    assert check_scaling("src", {}) == ScalingParams()


# ------------------------------------------------------------------ work bounds


@pytest.mark.parametrize(
    ("item", "message"),
    [
        (
            "T=1e-7",
            "--set: T: 1e-07 s is 1e+07 control cycles per second of motion; must be "
            ">= 0.0001 s (10000 cycles per second)",
        ),
        (
            "Ff=1e9",
            "--set: Ff: 1000000000 samples is a fly-wheel ring buffer of 8 GB; must be "
            "<= 100000 (800 kB)",
        ),
        (
            "timeout_factor=1e6",
            "--set: timeout_factor: 1e+06 budgets a run 1e+06 times its feasible duration; "
            "must be <= 100",
        ),
        ("T=1e309", "--set: T: must be a finite number > 0, got '1e309'"),
        ("Kf=inf", "--set: Kf: must be a finite number >= 0, got 'inf'"),
        ("Ff=inf", "--set: Ff: must be a whole number >= 1, got 'inf'"),
    ],
)
def test_values_that_size_work_are_bounded_up_front(tmp_path, capsys, item, message):
    from drfctl.cli import main

    out = tmp_path / "x.mcap"
    assert main(["run", "--set", item, "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"drfctl: error: {message}\n"
    assert not out.exists()  # refused before the output was claimed


def test_the_work_bounds_themselves_are_allowed():
    from drfctl.params import FF_MAX, T_MIN, TIMEOUT_FACTOR_MAX

    p = check_scaling("src", {"T": T_MIN, "Ff": FF_MAX, "timeout_factor": TIMEOUT_FACTOR_MAX})
    assert (p.T, p.Ff, p.timeout_factor) == (1e-4, 100_000, 100.0)
    with pytest.raises(ProfileError, match="ring buffer of 800 kB"):
        check_scaling("src", {"Ff": FF_MAX + 1})
