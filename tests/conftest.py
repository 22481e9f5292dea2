"""Shared fixtures: the bundled robot and tasks, loaded once per test session."""

from __future__ import annotations

import numpy as np
import pytest

from drfctl.path import Path
from drfctl.profiles import load_robot, load_scaling, load_task


@pytest.fixture(scope="session")
def robot():
    return load_robot("er3a-c60")


@pytest.fixture(scope="session")
def params():
    return load_scaling("paper")


@pytest.fixture(scope="session")
def circle():
    return load_task("circle")


@pytest.fixture(scope="session")
def pentagon():
    return load_task("pentagon")


@pytest.fixture(scope="session")
def circle_path(circle):
    return Path.from_task(circle)


@pytest.fixture
def rng():
    return np.random.default_rng(7)
