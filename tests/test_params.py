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
