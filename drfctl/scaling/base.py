"""Interfaces of the scaling layer: per-cycle state, a scaler, and an outer-loop controller."""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Iterator, Mapping, Sequence
from typing import NamedTuple, Protocol, TypeVar

import numpy as np


class _CycleStateFields(NamedTuple):
    k: int
    t: float
    q: np.ndarray
    qdot_prev: np.ndarray
    gamma: float
    gamma_dot_prev: float
    qddot_prev: np.ndarray
    override: float


class CycleState(_CycleStateFields):
    """State at the start of control cycle ``k``.

    t [s] = k T; q [rad]: measured configuration; qdot_prev [rad/s]: last commanded joint
    velocity; gamma [s]: path parameter (nominal time); gamma_dot_prev [-]: last gamma_dot;
    qddot_prev [rad/s^2]: last commanded joint acceleration (None given: zero, the robot at
    rest); override [-]: the safety system's allowed fraction of nominal speed, in [0, 1].

    A NamedTuple (immutable, made once a cycle): 0.4 us against a frozen dataclass's 1.4 us,
    whose ``__init__`` sets each field through ``object.__setattr__`` (measured).
    """

    __slots__ = ()

    def __new__(
        cls,
        k: int,
        t: float,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        gamma: float,
        gamma_dot_prev: float,
        qddot_prev: np.ndarray | None = None,
        override: float = 1.0,
    ) -> CycleState:
        if qddot_prev is None:
            qddot_prev = np.zeros_like(qdot_prev)
        return tuple.__new__(cls, (k, t, q, qdot_prev, gamma, gamma_dot_prev, qddot_prev, override))


V = TypeVar("V")


class FormedWhenRead(Mapping[str, V]):
    """A cycle's values by name, formed (:meth:`_form`) when first read and kept: what a
    cycle computes in one compiled call (the QP's objectives, its caps' bounds) by part
    only for an inspection. Subclasses set ``_values = None`` and give :meth:`_form`
    (abstract: a subclass without it cannot be made)."""

    __slots__ = ("_values",)
    _values: dict[str, V] | None

    @abstractmethod
    def _form(self) -> dict[str, V]:
        """Every value by name, computed (called once, on the first read)."""

    def _all(self) -> dict[str, V]:
        if self._values is None:
            self._values = self._form()
        return self._values

    def __getitem__(self, name: str) -> V:
        return self._all()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


class ScalerStep(NamedTuple):
    """What a scaler commands for one cycle.

    qdot [rad/s]: joint velocity for the cycle; gamma_dot [-]: the scaling variable v of (2);
    status: solver status text ("solved" when usable); solve_time_us [us]: solver time;
    sigma_min: smallest singular value of the tool Jacobian at the cycle's configuration;
    gamma_dot_cap [-]: the upper bound the scaler put on gamma_dot this cycle (speed override,
    saturation by u, gamma_dot_max, the end of the path), NaN where not known;
    envelope_cap [-]: the look-ahead speed envelope's upper bound on gamma_dot this cycle,
    NaN for a scaler without one; tool_position (3,) [m] and tool_rotation (3, 3): the tool
    pose at the cycle's configuration where the scaler computed it (the run's record then
    takes it rather than computing the kinematics again), else None.
    """

    qdot: np.ndarray
    gamma_dot: float
    status: str
    solve_time_us: float
    sigma_min: float = float("nan")  # smallest singular value of the tool Jacobian, if known
    gamma_dot_cap: float = float("nan")
    envelope_cap: float = float("nan")
    tool_position: np.ndarray | None = None
    tool_rotation: np.ndarray | None = None


def reported_tool_poses(steps: Sequence[ScalerStep]) -> tuple[np.ndarray, np.ndarray] | None:
    """The tool positions (N, 3) [m] and rotations (N, 3, 3) the scaler reported with each of
    ``steps`` (the kinematics of its cycle, at the cycle's q), or None if any step lacks
    them (then they are to be computed)."""
    return stacked_tool_poses([s.tool_position for s in steps], [s.tool_rotation for s in steps])


def stacked_tool_poses(
    positions: Sequence[np.ndarray | None], rotations: Sequence[np.ndarray | None]
) -> tuple[np.ndarray, np.ndarray] | None:
    """The steps' reported tool positions (N, 3) [m] and rotations (N, 3, 3) stacked, or
    None if there are none or any step lacks them (see :func:`reported_tool_poses`)."""
    if not positions or any(p is None for p in positions) or any(r is None for r in rotations):
        return None
    return np.array(positions), np.array(rotations)


class Scaler(Protocol):
    """A trajectory scaling method: the 'saturation block' between u and gamma_dot (Fig. 2)."""

    def step(self, state: CycleState, u: float) -> ScalerStep:
        """Joint velocity and gamma_dot for the cycle, given the requested speed ratio ``u``."""
        ...


class Command(NamedTuple):
    """One cycle's command with the outer loop's signals (6)-(7).

    u: input given to the scaler; u_f: fly-wheel term; e_gamma [s]: gamma_ref - gamma;
    gamma_ref [s]; gamma_dot_ref [-].
    """

    step: ScalerStep
    u: float
    u_f: float
    e_gamma: float
    gamma_ref: float
    gamma_dot_ref: float

    @property
    def qdot(self) -> np.ndarray:
        return self.step.qdot

    @property
    def gamma_dot(self) -> float:
        return self.step.gamma_dot


class Controller(Protocol):
    """What the closed loop calls every cycle.

    setup_s [s]: what the method computed before the first cycle took (the look-ahead
    envelope; 0 for the feedback methods).
    """

    setup_s: float

    def step(self, state: CycleState) -> Command: ...
