"""Every --json prints strict JSON: non-finite floats become null, never NaN/Infinity."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drfctl.cli import main
from drfctl.inspection import inspect_file
from drfctl.strict_json import dumps, finite_or_none


def _strict(text: str):
    def refuse(constant: str):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_values_become_null_at_any_depth():
    value = {
        "a": math.nan,
        "b": [1.0, math.inf, {"c": -math.inf}],
        "d": np.float64("nan"),
        "e": np.array([1.0, np.nan]),
        "f": (np.int64(3), "x", None, True),
    }
    assert finite_or_none(value) == {
        "a": None,
        "b": [1.0, None, {"c": None}],
        "d": None,
        "e": [1.0, None],
        "f": [3, "x", None, True],
    }
    assert dumps(value) == (
        '{"a": null, "b": [1.0, null, {"c": null}], "d": null, "e": [1.0, null], '
        '"f": [3, "x", null, true]}'
    )
    assert dumps({"x": 0.1}) == json.dumps({"x": 0.1})  # finite values as before


def test_inspect_json_of_a_log_with_nan_sigma_min_is_strict(tmp_path, capsys):
    log = tmp_path / "none.mcap"
    assert main(["run", "--method", "none", "--set", "T=0.008", "--out", str(log)]) == 0
    report = inspect_file(log)
    assert math.isnan(report["sigma_min_smallest"])  # method none computes no sigma_min
    assert "NaN" in json.dumps(report)  # what the plain encoder would have printed
    capsys.readouterr()
    assert main(["inspect", str(log), "--json"]) == 0
    out = _strict(capsys.readouterr().out)
    assert out["sigma_min_smallest"] is None
    assert out["metrics"]["method"] == "none"


@pytest.mark.parametrize("method", ["drf", "none"])
def test_run_json_is_strict(capsys, method):
    assert main(["run", "--method", method, "--set", "T=0.008", "--json"]) == 0
    out = _strict(capsys.readouterr().out)
    assert out["method"] == method and out["peak_jerk_ratio"] is None
