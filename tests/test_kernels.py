"""drfctl/_kernels.c against the numpy implementations it compiles (the references)."""

import array
import math

import numpy as np
import pytest
from conftest import random_box_qp


def test_the_kernels_are_built():
    """hatch_build.py compiles them at install; without them the step takes 1.7-2.2 x as
    long (benchmarks/kernel_agreement.py)."""
    from drfctl import limits, linalg, plan_kernel, stream
    from drfctl.limits import position
    from drfctl.scaling import drf, envelope, qp
    from drfctl.scaling.terms import tracking

    assert qp._kernel is not None, "drfctl/_kernels.c was not compiled"
    assert limits._intersect is not None and position._braking_box is not None
    assert tracking._residual is not None and tracking._gram is not None
    assert linalg._sigma_min is not None and drf._window_sum is not None
    assert envelope._min_cap is not None and envelope._path_accel_range is not None
    assert envelope._envelope_bounds is not None
    assert plan_kernel.planner_motion is not None and stream._hermite_motion is not None
    from drfctl.limits import compiled as box_compiled
    from drfctl.scaling.terms import compiled as sum_compiled

    assert box_compiled._default_box is not None and sum_compiled._qp_objective is not None
    from drfctl import rotations, simulate

    assert simulate._integrate is not None and rotations._quaternions is not None


@pytest.mark.parametrize("n", [2, 7, 8, 16])
def test_active_set_takes_the_reference_steps(n):
    """The C iterations against the numpy ones (the same algorithm, another summation
    order): the same outcome from the same start set, and x equal to round-off, on random
    QPs from random start sets, of 1 to 6 iterations, degenerate ones included."""
    from drfctl.scaling import qp

    rng = np.random.default_rng(n)
    outcomes = set()
    for trial in range(300):
        problem = random_box_qp(rng, n)
        if trial % 10 == 0:  # a singular P: NaN solves, rejected by both
            P = problem.P.copy()
            P[:, 0] = P[0, :] = 0.0
            problem = problem._replace(P=P)
        at_lo = rng.random(n) < 0.2
        at_up = (rng.random(n) < 0.2) & ~at_lo
        if trial % 7 == 0:
            at_up[0] = at_lo[0] = True  # both ends at once: fixed at the lower one
        active = qp.ActiveSet.of(at_lo, at_up)
        if trial % 3 == 1:  # the optimal set, as the warm start mostly has it
            with np.errstate(invalid="ignore"):
                optimal = qp._active_set_iterations(problem, active, 20)
            active = active if optimal is None else optimal[1]
        max_iter = int(rng.integers(1, 7))
        with np.errstate(invalid="ignore"):
            ref = qp._active_set_iterations(problem, active, max_iter)
        got = qp.solve_on_active_set(problem, active, max_iter)
        assert (got is None) == (ref is None)
        if ref is not None:
            np.testing.assert_allclose(got[0], ref[0], rtol=1e-11, atol=1e-12)
            assert np.array_equal(got[1].at_lo, ref[1].at_lo)
            assert np.array_equal(got[1].at_up, ref[1].at_up)
            outcomes.add("same set" if got[1] is active else "another set")
        else:
            outcomes.add("none")
    assert outcomes == {"same set", "another set", "none"}


def test_active_set_refuses_wrong_buffers():
    from drfctl.scaling import qp

    m = 3
    args = [np.eye(m), np.ones(m), -np.ones(m), np.ones(m), np.zeros(m, bool), np.zeros(m, bool)]
    out = [np.empty(m), np.empty(m, bool), np.empty(m, bool)]
    assert qp._kernel.active_set(*args, 1, *out) == 1
    with pytest.raises(ValueError, match="P"):
        qp._kernel.active_set(np.eye(m + 1), *args[1:], 1, *out)
    with pytest.raises(ValueError, match="at_lo"):
        qp._kernel.active_set(*args[:4], np.zeros(m), args[5], 1, *out)
    with pytest.raises(ValueError, match="c"):
        qp._kernel.active_set(args[0], np.ones(17), *args[2:], 1, *out)
    with pytest.raises(TypeError):
        qp._kernel.active_set(*args)


def _numpy_box(box, *args):
    from drfctl import limits
    from drfctl.limits import compiled, position

    saved = limits._intersect, position._braking_box, compiled._default_box
    limits._intersect = position._braking_box = compiled._default_box = None
    try:
        return box.velocity_box(*args)
    finally:
        limits._intersect, position._braking_box, compiled._default_box = saved


def test_the_joint_box_gives_numpys_bits_inside_beyond_and_at_the_limits(robot):
    """Element-wise IEEE arithmetic: the compiled box is numpy's to the bit, NaN included,
    and so is the fallback where the boxes do not meet (a joint beyond its limit)."""
    from drfctl.limits import JointBox, default_limits

    box = JointBox(default_limits(robot.limits))
    lim = robot.limits
    rng = np.random.default_rng(5)
    span = lim.q_max - lim.q_min
    for trial in range(400):
        q = lim.q_min + rng.uniform(-0.05, 1.05, 6) * span  # some beyond a limit
        if trial % 5 == 0:
            q[trial % 6] = (lim.q_min if trial % 2 else lim.q_max)[trial % 6]  # at one
        qdot_prev = rng.uniform(-1.2, 1.2, 6) * lim.qdot_max  # some above qdot_max
        if trial % 17 == 0:
            qdot_prev[0] = np.nan
        T = float(rng.choice([0.001, 0.002, 0.008]))
        got = box.velocity_box(q, qdot_prev, T, np.zeros(6))
        ref = _numpy_box(box, q, qdot_prev, T, np.zeros(6))
        np.testing.assert_array_equal(got.lower, ref.lower)
        np.testing.assert_array_equal(got.upper, ref.upper)


def _contexts(robot, circle, params, second_order: bool):
    """Cycle contexts of a real run: far from and on the path, small and large errors."""
    from dataclasses import replace

    from drfctl.scaling import QPScaler
    from drfctl.scaling.base import CycleState
    from drfctl.stream import SimulatedStream

    p = replace(params, second_order=int(second_order))
    stream = SimulatedStream(robot, circle, p, 0.85)
    scaler = QPScaler(robot, stream, p)
    rng = np.random.default_rng(11)
    for k in range(60):
        gamma = 0.85 * k / 59
        q = stream.q_start + (0.0 if k % 10 == 0 else rng.normal(0.0, 0.05, 6))
        qdot_prev = rng.normal(0.0, 0.3, 6)
        state = CycleState(k, 0.002 * k, q, qdot_prev, gamma, float(rng.uniform(0, 1)))
        yield scaler, scaler.context(state, 1.0, float(rng.uniform(0.0, 1.2)))


@pytest.mark.parametrize("second_order", [False, True])
def test_the_tracking_residual_and_its_gram_match_numpy(robot, circle, params, second_order):
    from drfctl.scaling.terms import tracking

    for scaler, ctx in _contexts(robot, circle, params, second_order):
        term = scaler.tracking
        res = term.residual(ctx)
        obj = term.objective_of(res)
        saved = tracking._residual, tracking._gram
        tracking._residual = tracking._gram = None
        try:
            ref = term.residual(ctx)
            ref_obj = term.objective_of(ref)
        finally:
            tracking._residual, tracking._gram = saved
        # element-wise (and a 3-term dot): numpy's bits; the gram's sums to round-off
        np.testing.assert_array_equal(res.A, ref.A)
        np.testing.assert_array_equal(res.b, ref.b)
        scale = float(np.abs(ref_obj.P).max())
        np.testing.assert_allclose(obj.P, ref_obj.P, rtol=1e-13, atol=1e-15 * scale)
        np.testing.assert_allclose(obj.c, ref_obj.c, rtol=1e-13, atol=1e-15 * scale)
        assert math.isfinite(float(obj.c.sum()))


def test_the_default_box_in_one_call_is_the_limits_intersected_one_by_one(robot):
    """default_box (the three default limits and their intersection, one call) against
    the compiled boxes intersected one by one: the same bits, inside, at and beyond the
    limits, NaN included; an empty box (a joint beyond its limit, the acceleration box
    apart) is left to the generic path, which resolves it."""
    from drfctl import limits
    from drfctl.limits import JointBox, compiled, default_limits

    box = JointBox(default_limits(robot.limits))
    lim = robot.limits
    rng = np.random.default_rng(8)
    span = lim.q_max - lim.q_min
    outcomes = set()
    for trial in range(600):
        q = lim.q_min + rng.uniform(-0.05, 1.05, 6) * span
        if trial % 5 == 0:
            q[trial % 6] = (lim.q_min if trial % 2 else lim.q_max)[trial % 6]
        qdot_prev = rng.uniform(-1.2, 1.2, 6) * lim.qdot_max
        if trial % 17 == 0:
            qdot_prev[trial % 6] = np.nan
        T = float(rng.choice([0.001, 0.002, 0.008]))
        fused = compiled.default_box(box.limits, q, qdot_prev, T)
        boxes = box.boxes(q, qdot_prev, T)
        lower, upper, meet = limits._intersection(boxes, 6)
        outcomes.add(meet)
        if not meet:
            assert fused is None
            continue
        np.testing.assert_array_equal(fused.lower, lower)
        np.testing.assert_array_equal(fused.upper, upper)
    assert outcomes == {True, False}


def test_the_default_box_is_for_the_default_limits_alone(robot):
    """Other limits, another order, a subclass, a batch: no compiled box (None), so the
    generic intersection serves them."""
    from drfctl.limits import VelocityLimit, compiled, default_limits
    from drfctl.robot import JointLimits

    lim = robot.limits
    limits = default_limits(lim)
    q, qdot = robot.q_seed, np.zeros(6)
    assert compiled.default_box(limits, q, qdot, 0.002) is not None

    class Slower(VelocityLimit):
        pass

    jerk = JointLimits(**{**vars(lim), "qdddot_max": np.full(6, 500.0)})
    for other in (
        limits[::-1],
        limits[:2],
        [limits[0], Slower(lim.qdot_max), limits[2]],
        default_limits(jerk),
    ):
        assert compiled.default_box(other, q, qdot, 0.002) is None
    assert compiled.default_box(limits, np.array([q, q]), np.zeros((2, 6)), 0.002) is None
    assert compiled.default_box(limits, q.astype(np.float32), qdot, 0.002) is None


@pytest.mark.parametrize("second_order", [False, True])
def test_the_default_terms_in_one_call_are_their_generic_sum_to_the_bit(
    robot, circle, params, second_order
):
    """qp_objective (residual, gram and the two sums in one call) against the terms'
    objectives summed as QPScaler sums them: A, b, P and c to the bit, far from and near a
    singularity (the damping weight grows), at any requested u."""
    from drfctl.scaling.terms.compiled import default_objective

    rng = np.random.default_rng(21)
    for i, (scaler, ctx) in enumerate(_contexts(robot, circle, params, second_order)):
        sigma = (ctx.sigma_min, 0.3 * params.singular_sigma, 0.0)[i % 3]
        ctx = ctx._replace(sigma_min=sigma, u=float(rng.uniform(-0.2, 2.5)))
        residual, P, c = default_objective(scaler.tracking, scaler.terms, ctx)
        ref = scaler.tracking.residual(ctx)
        objectives = [scaler.tracking.objective_of(ref)]
        objectives += [term.objective(ctx) for term in scaler.terms]
        want_P = (objectives[0].P + objectives[1].P) + objectives[2].P
        want_c = (objectives[0].c + objectives[1].c) + objectives[2].c
        np.testing.assert_array_equal(residual.A, ref.A)
        np.testing.assert_array_equal(residual.b, ref.b)
        np.testing.assert_array_equal(P, want_P)
        np.testing.assert_array_equal(c, want_c)
    assert scaler.damping.weight(0.0) > scaler.damping.weight(1.0)


def test_the_default_terms_in_one_call_are_for_those_terms_alone(robot, circle, params):
    """A posture term, a subclass of a term, another order: no compiled sum (None), so the
    generic sum serves them; a context the kernel refuses (lists) too."""
    from drfctl.scaling.terms import Damping, Posture
    from drfctl.scaling.terms.compiled import default_objective

    scaler, ctx = next(_contexts(robot, circle, params, False))
    ratio, damping = scaler.terms
    assert default_objective(scaler.tracking, scaler.terms, ctx) is not None

    class Stiffer(Damping):
        pass

    stiffer = Stiffer(6, 2 * params.damping, params.singular_sigma, params.singular_damping)
    posture = Posture(params.posture_weight, params.posture_gain, robot.q_seed)
    for terms in ([damping, ratio], [ratio], [ratio, stiffer], [ratio, damping, posture]):
        assert default_objective(scaler.tracking, terms, ctx) is None
    listed = ctx._replace(state=ctx.state.__class__(0, 0.0, ctx.state.q, [0.0] * 6, 0.0, 0.0))
    assert default_objective(scaler.tracking, scaler.terms, listed) is None


def test_the_compiled_default_sum_and_box_refuse_wrong_sizes():
    from drfctl import _kernels as k

    v3, v6 = np.zeros(3), np.zeros(6)
    inputs = (np.zeros((6, 6)), 0.002, 0.0, *([v3] * 7), None, 0.1, 1.0, 1.0, 0.0)
    outs = [np.empty((6, 7)), np.empty(6), np.empty((7, 7)), np.empty(7)]
    k.qp_objective(*inputs, np.ones(6), 1.0, 1.0, 0.1, v6, *outs)  # the right sizes
    with pytest.raises(ValueError, match="qdot_prev"):
        k.qp_objective(*inputs, np.ones(6), 1.0, 1.0, 0.1, np.zeros(5), *outs)
    with pytest.raises(ValueError, match="P"):
        k.qp_objective(*inputs, np.ones(6), 1.0, 1.0, 0.1, v6, *outs[:2], np.empty(7), outs[3])
    with pytest.raises(TypeError):
        k.qp_objective(*inputs, np.ones(6), 1.0, "fast", 0.1, v6, *outs)
    with pytest.raises(ValueError, match="step"):
        k.default_box(*([v6] * 8), np.zeros(5), np.empty(6), np.empty(6))
    with pytest.raises(ValueError, match="upper"):
        k.default_box(*([v6] * 9), np.empty(6), np.empty(5))


def test_the_kernels_refuse_wrong_sizes():
    from drfctl import _kernels as k

    v3, out = np.zeros(3), np.empty(6)
    with pytest.raises(ValueError, match="q"):
        k.braking_box(np.zeros(16), *([np.zeros(16)] * 5), np.empty(16), np.empty(16))
    with pytest.raises(ValueError, match="upper"):
        k.braking_box(*([np.zeros(6)] * 6), np.empty(6), np.empty(5))
    with pytest.raises(TypeError):
        k.intersect((np.zeros(6),), (), np.empty(6), np.empty(6))
    with pytest.raises(ValueError, match="J"):
        k.tracking_residual(np.zeros(7), 0.002, 0.0, *([v3] * 7), None, 0.1, 1, 1, 0, out, out)
    with pytest.raises(ValueError, match="A"):
        k.tracking_residual(
            np.zeros((6, 6)), 0.002, 0.0, *([v3] * 7), None, 0.1, 1, 1, 0, np.empty(6), out
        )
    with pytest.raises(ValueError, match="P"):
        k.weighted_gram(np.zeros((6, 7)), np.ones(6), np.zeros(6), np.empty(7), np.empty(7))
    grid, rows = np.linspace(0.0, 1.0, 5), np.zeros((5, 6))
    for bad, name in (((grid, grid[:4], rows, rows), "caps"), ((grid, grid, rows[:4], rows), "dq")):
        with pytest.raises(ValueError, match=name):
            k.envelope_bounds(*bad, np.ones(6), 0.3, 0.5, 0.002, 1.5, 1e-9)
    with pytest.raises(ValueError, match="qddot_max"):
        k.envelope_bounds(grid, grid, rows, rows, np.ones(16), 0.3, 0.5, 0.002, 1.5, 1e-9)


def test_the_envelopes_acceleration_range_gives_pythons_bits(robot, circle, params):
    """Scalar IEEE arithmetic in both: the same (lo, hi) to the bit, at and between grid
    points, at rest and fast, flat joints (the stops) included."""
    from drfctl.scaling import envelope as env_module
    from drfctl.scaling.envelope import stream_envelope
    from drfctl.stream import SimulatedStream

    stream = SimulatedStream(robot, circle, params, 0.85)
    env = stream_envelope(robot, stream, params.envelope_margin)
    rng = np.random.default_rng(2)
    gammas = np.concatenate([env._grid[:50], rng.uniform(-0.1, 0.95, 300)])
    saved = env_module._path_accel_range
    checked = 0
    for g in gammas:
        for v0 in (0.0, float(rng.uniform(0.0, 1.5)), 3.0):
            got = env.path_accel_range(float(g), v0)
            env_module._path_accel_range = None
            try:
                ref = env.path_accel_range(float(g), v0)
            finally:
                env_module._path_accel_range = saved
            assert got == ref
            checked += 1
    assert checked == 3 * len(gammas)


def test_a_batch_of_configurations_takes_numpys_broadcasting(robot):
    """The log writer asks for the boxes of a whole batch (N, n) at once: numpy serves it,
    row by row equal to the one-cycle boxes the kernels give."""
    from drfctl.limits import JointBox, default_limits

    box = JointBox(default_limits(robot.limits))
    rng = np.random.default_rng(9)
    q = robot.q_seed + rng.normal(0.0, 0.3, (20, 6))
    qdot_prev = rng.normal(0.0, 0.5, (20, 6))
    batch = box.boxes(q, qdot_prev, 0.002, np.zeros((20, 6)))
    for k in range(20):
        one = box.boxes(q[k], qdot_prev[k], 0.002, np.zeros(6))
        for b, o in zip(batch, one, strict=True):
            np.testing.assert_array_equal(b.lower[k] if b.lower.ndim == 2 else b.lower, o.lower)
            np.testing.assert_array_equal(b.upper[k] if b.upper.ndim == 2 else b.upper, o.upper)


@pytest.mark.parametrize("shape", [(6, 6), (6, 7), (6, 3), (6, 8), (7, 6), (1, 1)])
def test_the_smallest_singular_value_matches_lapack(shape):
    """Jacobi against LAPACK's SVD: to 2e-15 of the largest singular value, on matrices
    scaled over 12 decades, near rank-deficient ones and exactly singular ones included."""
    from drfctl import _kernels

    rng = np.random.default_rng(shape[0] * 10 + shape[1])
    for trial in range(300):
        a = rng.normal(size=shape) * 10.0 ** rng.uniform(-6, 6)
        if trial % 5 == 0 and shape[1] > 1:
            a[:, 0] = a[:, 1] * (1.0 + 1e-9 * rng.normal())
        if trial % 7 == 0 and shape[1] > 1:
            a[:, 0] = a[:, 1]
        ref = np.linalg.svd(a, compute_uv=False)
        got = _kernels.smallest_singular_value(a)
        assert abs(got - ref[-1]) <= 2e-15 * ref[0]
    assert math.isnan(_kernels.smallest_singular_value(np.full(shape, np.nan)))
    assert _kernels.smallest_singular_value(np.zeros(shape)) == 0.0
    with pytest.raises(ValueError, match="J"):
        _kernels.smallest_singular_value(np.zeros(6))


def test_arguments_a_kernel_does_not_take_go_to_numpy(robot, circle, params):
    """A stream or limit of someone else's may hand lists or float32 arrays, a term a
    Fortran-ordered P: the kernels refuse them and the numpy references serve, with the
    same results as for float64 arrays."""
    from drfctl import linalg
    from drfctl.limits import JointBox, VelocityBox, default_limits
    from drfctl.planner import Setpoint
    from drfctl.scaling import qp

    scaler, ctx = next(_contexts(robot, circle, params, False))
    term = scaler.tracking
    ahead = ctx.ahead
    as_lists = ahead._replace(position=ahead.position.tolist(), dpos=ahead.dpos.tolist())
    assert isinstance(as_lists, Setpoint)
    listed = term.residual(ctx._replace(ahead=as_lists))
    np.testing.assert_array_equal(listed.b, term.residual(ctx).b)

    class ListLimit:  # a limit whose box is lists
        name, hard = "lists", True

        def velocity_box(self, q, qdot_prev, T, qddot_prev=None):
            return VelocityBox([-10.0] * len(q), [10.0] * len(q))

    limits = default_limits(robot.limits)
    q = robot.q_seed.astype(np.float32)  # float32: the braking box falls back too
    with_lists = JointBox([*limits, ListLimit()]).velocity_box(q, np.zeros(6), 0.002)
    plain = JointBox(limits).velocity_box(q.astype(float), np.zeros(6), 0.002)
    np.testing.assert_allclose(with_lists.lower, plain.lower, rtol=1e-6)
    np.testing.assert_allclose(with_lists.upper, plain.upper, rtol=1e-6)

    rng = np.random.default_rng(4)
    problem = random_box_qp(rng)
    none = np.zeros(7, dtype=bool)
    start = qp.ActiveSet.of(none, none)
    fortran = problem._replace(P=np.asfortranarray(problem.P))  # not C-contiguous
    assert not fortran.P.flags.c_contiguous
    got = qp.solve_on_active_set(fortran, start, 20)
    ref = qp.solve_on_active_set(problem, start, 20)
    assert (got is None) == (ref is None)
    if ref is not None:
        np.testing.assert_allclose(got[0], ref[0], rtol=1e-11, atol=1e-12)
    J32 = rng.normal(size=(6, 6)).astype(np.float32)
    assert linalg.smallest_singular_value(J32) == pytest.approx(
        float(np.linalg.svd(J32.astype(float), compute_uv=False)[-1]), rel=1e-6
    )


def test_the_window_sum_is_numpys_to_the_bit():
    """numpy's pairwise summation (8 accumulators, blocks of 128, halves at multiples of 8)
    replicated: the same bits as ndarray.sum() on every length to 1,200 and over 16 decades
    of magnitudes, signed zeros, infinities and NaN included."""
    from drfctl import _kernels

    rng = np.random.default_rng(8)
    lengths = [*range(300), 500, 501, 777, 1000, 1024, 1100, 1200]
    for n in lengths:
        for _ in range(3):
            a = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, n)
            got, ref = _kernels.window_sum(a), float(a.sum())
            assert got == ref or (math.isnan(got) and math.isnan(ref)), n
    for special in (np.full(9, -0.0), np.full(3, -0.0), np.array([1.0, np.inf, -np.inf])):
        with np.errstate(invalid="ignore"):  # inf - inf
            got, ref = _kernels.window_sum(special), float(special.sum())
        assert math.copysign(1.0, got) == math.copysign(1.0, ref) or math.isnan(ref)
        assert got == ref or (math.isnan(got) and math.isnan(ref))
    with pytest.raises(ValueError, match="float64"):
        _kernels.window_sum(np.zeros(4, dtype=np.float32))


def test_drf_with_the_compiled_window_sum_is_the_same_run(robot, circle, params):
    from drfctl.runner import run_stream
    from drfctl.scaling import drf
    from drfctl.stream import SimulatedStream

    def trace():
        stream = SimulatedStream(robot, circle, params, 0.85)
        return run_stream(robot, stream, params, "drf", "circle").trace

    compiled = trace()
    saved = drf._window_sum, drf._drf_input, drf._flywheel_wind
    drf._drf_input = drf._flywheel_wind = None  # input and push in Python, the sum compiled
    try:
        summed = trace()
        drf._window_sum = None  # and the window's sum in numpy too
        reference = trace()
    finally:
        drf._window_sum, drf._drf_input, drf._flywheel_wind = saved
    for other in (summed, reference):
        for name in ("u", "u_f", "e_gamma", "gamma_dot", "qdot"):
            np.testing.assert_array_equal(getattr(compiled, name), getattr(other, name))
    assert np.ptp(compiled.u_f) > 0.0 and np.ptp(compiled.e_gamma) > 0.0  # both at work


def test_the_compiled_drf_input_is_the_pid_and_fly_wheel_step_by_step():
    """drf_input against PID and FlyWheel.value on random errors and windows, the PID's
    memory updated alike (the first call without a derivative)."""
    from drfctl import _kernels
    from drfctl.scaling import PID, FlyWheel

    rng = np.random.default_rng(17)
    for Ff in (1, 7, 125, 300):
        ref_pid, pid = PID(3.0, 1.5, 0.2, 0.002), PID(3.0, 1.5, 0.2, 0.002)
        fly = FlyWheel(0.7, Ff, 0.002)
        for k in range(50):
            fly.push(float(rng.uniform(0, 1)), float(rng.uniform(0, 2)))
            t, gamma = 0.002 * k, float(rng.uniform(0, 0.002 * k + 1e-3))
            e = t - gamma
            want_u_f = fly.value()
            want_u = 1.0 + ref_pid(e) + want_u_f
            got = _kernels.drf_input(pid.memory, fly.window, fly.gain, t, gamma, 1.0)
            assert got == (want_u, want_u_f, e)
            np.testing.assert_array_equal(pid.memory, ref_pid.memory)
        assert pid.e_prev == e and pid.integral == ref_pid.integral
    with pytest.raises(ValueError, match="pid"):
        _kernels.drf_input(np.zeros(6), np.zeros(3), 1.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="window"):
        _kernels.drf_input(np.zeros(7), np.zeros(0), 1.0, 0.0, 0.0, 1.0)


def test_the_compiled_fly_wheel_wind_is_delay_recovery_s_push_step_by_step():
    """flywheel_wind against DelayRecovery.step's push in Python (its two ways of choosing
    what counts as known), on random speeds, overrides below, at and above 1, NaN and
    infinite caps: the same window bit for bit, the head wrapping around."""
    from drfctl import _kernels
    from drfctl.override import gamma_dot_cap
    from drfctl.scaling import FlyWheel

    rng = np.random.default_rng(23)
    caps = [math.nan, math.inf, 0.3, 1.2]
    for Ff in (1, 3, 50):
        for on_cap in (False, True):
            ref, fly = FlyWheel(0.7, Ff, 0.002), FlyWheel(0.7, Ff, 0.002)
            for k in range(3 * Ff + 5):
                gd, u = float(rng.uniform(0, 1.5)), float(rng.uniform(0, 1.5))
                override = float(rng.choice([0.0, 0.4, 1.0, 1.3, math.nan]))
                step_cap = caps[k % 4] if k % 2 else float(rng.uniform(0, 1.5))
                if on_cap:
                    known = min(u, step_cap)
                    ref.push(min(gd, known), known)
                else:
                    ref.push(gd, min(u, gamma_dot_cap(override)))
                _kernels.flywheel_wind(fly.window, fly.at, gd, u, override, step_cap, on_cap)
                assert fly.window.tobytes() == ref.window.tobytes() and fly.head == ref.head
    fly = FlyWheel(1.0, 3, 0.1)
    with pytest.raises(ValueError, match="at"):
        _kernels.flywheel_wind(fly.window, np.array([3.0]), 1.0, 1.0, 1.0, 1.0, False)
    with pytest.raises(ValueError, match="window"):
        _kernels.flywheel_wind(np.zeros(0), fly.at, 1.0, 1.0, 1.0, 1.0, False)


def test_the_envelopes_smallest_cap_gives_pythons_bits(robot, circle, params):
    """min_cap's bisection, clamps and comparisons as Python's: the same float, over windows
    inside, across and outside the grid, empty and reversed ones and NaN included."""
    from drfctl.scaling import envelope as env_module
    from drfctl.scaling.envelope import stream_envelope
    from drfctl.stream import SimulatedStream

    env = stream_envelope(robot, SimulatedStream(robot, circle, params, 0.85), 0.02)
    rng = np.random.default_rng(6)
    grid = env._grid
    windows = [(g, g) for g in grid[:20]] + [(grid[5], grid[60]), (-1.0, 2.0), (0.9, 0.1)]
    windows += [tuple(rng.uniform(-0.05, 0.9, 2)) for _ in range(400)]
    windows += [(g, g + 0.002 * rng.uniform(0.0, 1.5)) for g in rng.uniform(0.0, 0.85, 400)]
    windows += [(math.nan, 0.3), (0.3, math.nan)]
    saved = env_module._min_cap
    for g0, g1 in windows:
        got = env.min_cap(float(g0), float(g1))
        env_module._min_cap = None
        try:
            ref = env.min_cap(float(g0), float(g1))
        finally:
            env_module._min_cap = saved
        assert got == ref or (math.isnan(got) and math.isnan(ref)), (g0, g1)


def test_the_envelopes_bounds_in_one_call_give_pythons_bits(robot, circle, params):
    """envelope_bounds against EnvelopeCap.bounds_of (the envelope's own queries, numpy
    kernels off): the same (lift, cap) at and between grid points, outside the grid, at rest,
    fast, beyond any feasible speed (no gamma_ddot range) and with gamma_dot_max binding."""
    from drfctl.scaling import envelope as env_module
    from drfctl.scaling.base import CycleState
    from drfctl.scaling.envelope import EnvelopeCap, stream_envelope
    from drfctl.stream import SimulatedStream

    env = stream_envelope(robot, SimulatedStream(robot, circle, params, 0.85), 0.02)
    rng = np.random.default_rng(8)
    gammas = np.concatenate([env._grid[:40], rng.uniform(-0.1, 0.95, 300), [-0.0, 0.85]])
    saved = [env_module._path_accel_range, env_module._min_cap]
    q = np.zeros(robot.dof)
    checked = 0
    for gamma_dot_max in (1.5, 0.3):
        cap = EnvelopeCap(env, params.T, gamma_dot_max)
        for g in gammas.tolist():
            for v0 in (0.0, float(rng.uniform(0.0, 1.5)), 3.0, 40.0):
                got = cap.bounds(CycleState(0, 0.0, q, q, g, v0), 1.0)
                env_module._path_accel_range = env_module._min_cap = None
                try:
                    ref = cap.bounds_of(g, v0)
                finally:
                    env_module._path_accel_range, env_module._min_cap = saved
                assert got == ref, (g, v0)
                checked += 1
    assert checked == 2 * 4 * len(gammas)


def test_an_integer_array_of_the_right_size_is_refused_not_read_as_doubles():
    from drfctl import _kernels

    q = np.arange(6, dtype=np.int64)  # 8-byte items, as float64's
    out = [np.empty(6), np.empty(6)]
    with pytest.raises(ValueError, match="format 'l'"):
        _kernels.braking_box(q, *([np.zeros(6)] * 5), *out)
    with pytest.raises(ValueError, match="format"):
        _kernels.window_sum(np.zeros(4, dtype=np.int64))
    flags = np.zeros(3, dtype=np.uint8)  # 1-byte items, as bool's
    args = [np.eye(3), np.ones(3), -np.ones(3), np.ones(3), flags, np.zeros(3, bool)]
    with pytest.raises(ValueError, match="format"):
        _kernels.active_set(*args, 1, np.empty(3), np.empty(3, bool), np.empty(3, bool))


def test_more_joints_than_the_kernels_take_go_to_numpy(robot, circle, params):
    """The kernels take up to 15 joints (16 QP variables): a bigger problem's pieces are
    refused and the numpy references serve them, the same numbers."""
    from drfctl.limits import JointBox, PositionLimit, VelocityLimit
    from drfctl.scaling import qp
    from drfctl.scaling.terms import Tracking
    from drfctl.scaling.terms.tracking import Residual

    n = 20
    rng = np.random.default_rng(12)
    box = JointBox([PositionLimit(-np.ones(n), np.ones(n), np.full(n, 5.0)),
                    VelocityLimit(np.full(n, 2.0))])  # fmt: skip
    q = rng.uniform(-0.9, 0.9, n)
    got = box.velocity_box(q, np.zeros(n), 0.002)
    ref_box = _numpy_box(box, q, np.zeros(n), 0.002)
    np.testing.assert_array_equal(got.lower, ref_box.lower)
    np.testing.assert_array_equal(got.upper, ref_box.upper)
    term = Tracking(1.0, 1.0, 10.0, 0.002, 1.0, 1.0)
    res = Residual(rng.normal(size=(6, n + 1)), rng.normal(size=6))
    obj = term.objective_of(res)
    WA = term.w[:, None] * res.A
    np.testing.assert_array_equal(obj.P, res.A.T @ WA)
    problem = random_box_qp(rng, n + 1)
    none = np.zeros(n + 1, dtype=bool)
    start = qp.ActiveSet.of(none, none)
    with np.errstate(invalid="ignore"):
        ref = qp._active_set_iterations(problem, start, 20)
    got_qp = qp.solve_on_active_set(problem, start, 20)
    assert (got_qp is None) == (ref is None)
    if ref is not None:
        np.testing.assert_array_equal(got_qp[0], ref[0])


class _Sub(np.ndarray):
    """An ndarray subclass: read through the buffer protocol, not numpy's C API."""


@pytest.mark.parametrize(
    "wrap",
    [
        lambda a: a.view(_Sub),
        lambda a: array.array("d", a.tolist()),
        lambda a: memoryview(a.copy()),
        lambda a: bytearray(a.tobytes()),  # 1-byte items: refused as not float64
    ],
)
def test_numpy_arrays_read_directly_give_what_the_buffer_protocol_gives(wrap):
    """numpy's own arrays are read through its C API (its buffer export costs ~0.2 us a
    call); any other object with the same values through the buffer protocol: the same
    bits, the same refusals."""
    from drfctl import _kernels

    rng = np.random.default_rng(7)
    q, lo, hi, a_t, a_t2, two_a = (rng.normal(size=6) for _ in range(6))
    lo, hi = -np.abs(lo) - 1.0, np.abs(hi) + 1.0
    args = (q, lo, hi, np.abs(a_t), np.abs(a_t2), np.abs(two_a))
    direct = [np.empty(6), np.empty(6)]
    _kernels.braking_box(*args, *direct)
    other = [wrap(np.empty(6)), wrap(np.empty(6))]
    if isinstance(other[0], bytearray):
        with pytest.raises(ValueError, match="format"):
            _kernels.braking_box(*(wrap(a) for a in args), *other)
        return
    _kernels.braking_box(*(wrap(a) for a in args), *other)
    for d, o in zip(direct, other, strict=True):
        assert np.frombuffer(memoryview(o).cast("B"), dtype=np.float64).tobytes() == d.tobytes()
    assert _kernels.window_sum(wrap(q)) == _kernels.window_sum(q) == float(np.sum(q))


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros(12)[::2], "contiguous"),  # a strided view
        (np.zeros(6, dtype=">f8"), "format"),  # big-endian float64
        (np.zeros(6, dtype=np.float32), "expected"),
    ],
)
def test_a_numpy_array_not_of_the_direct_layout_goes_to_the_buffer_protocol(bad, match):
    from drfctl import _kernels

    with pytest.raises((ValueError, BufferError), match=match):
        _kernels.braking_box(bad, *([np.ones(6)] * 5), np.empty(6), np.empty(6))


def test_a_read_only_numpy_output_is_refused():
    from drfctl import _kernels

    out = np.empty(6)
    out.flags.writeable = False
    with pytest.raises((ValueError, BufferError)):
        _kernels.braking_box(*([np.ones(6)] * 6), out, np.empty(6))


def test_the_closed_loops_integration_is_numpys_to_the_bit():
    """q + qdot T and (qdot - qdot_prev) / T element by element (no fused multiply-add),
    over values of every magnitude, signed zeros, infinities and NaN; arrays the kernel
    does not take (float32, 2-D) give numpy's own expressions."""
    from drfctl import simulate

    rng = np.random.default_rng(7)
    for n in (1, 6, 7, 40):
        for _ in range(200):
            q, qdot, prev = (rng.normal(size=n) * 10.0 ** rng.integers(-12, 4, n) for _ in "abc")
            qdot[rng.random(n) < 0.1] = rng.choice([0.0, -0.0, np.inf, -np.inf, np.nan])
            T = float(rng.choice([0.002, 1e-3, 0.004, 1.0 / 3.0]))
            q_next, qddot = simulate.integrate(q, qdot, prev, T)
            np.testing.assert_array_equal(q_next.view(np.int64), (q + qdot * T).view(np.int64))
            np.testing.assert_array_equal(qddot.view(np.int64), ((qdot - prev) / T).view(np.int64))
    q32 = rng.normal(size=6).astype(np.float32)
    qdot, prev = rng.normal(size=6), rng.normal(size=6)
    q_next, _ = simulate.integrate(q32, qdot, prev, 0.002)
    np.testing.assert_array_equal(q_next, q32 + qdot * 0.002)
    batch = rng.normal(size=(3, 6))
    q_next, qddot = simulate.integrate(batch, batch, batch[0], 0.002)
    assert q_next.shape == (3, 6) and qddot.shape == (3, 6)


def test_the_integration_kernel_refuses_wrong_sizes():
    from drfctl import _kernels

    a, out = np.zeros(6), np.empty(6)
    with pytest.raises(ValueError, match="qdot_prev"):
        _kernels.integrate(a, a, np.zeros(5), 0.002, out, np.empty(6))
    with pytest.raises(ValueError, match="qddot"):
        _kernels.integrate(a, a, a, 0.002, out, np.empty(7))
    with pytest.raises(TypeError):
        _kernels.integrate(a, a, a, "T", out, np.empty(6))


def test_the_quaternions_are_numpys_to_the_bit(rng):
    """Shepperd's method row by row: every branch (w, x, y, z the largest, and their ties:
    the half turns and the identity), matrices rounded to a decimal (not quite rotations),
    NaN rows (numpy's argmax takes the first NaN as the largest), and a strided view (the
    frame tree's 4 x 4 matrices' blocks) give the numpy reference's bits; wrong sizes and
    integers are refused, and a shape the kernel does not take goes to numpy."""
    from drfctl import _kernels
    from drfctl.rotations import quaternions_xyzw, quaternions_xyzw_numpy

    A = rng.normal(size=(4000, 3, 3))
    Q, _ = np.linalg.qr(A)
    R = Q * np.sign(np.linalg.det(Q))[:, None, None]  # proper rotations
    turns = [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
    R = np.concatenate([R, turns, np.round(R[:300], 1), -R[:50]])
    R[-7, 0, 0] = R[-6, 2, 2] = np.nan
    R[-5] = np.nan
    got, ref = quaternions_xyzw(R), quaternions_xyzw_numpy(R)
    finite = np.isfinite(ref).all(axis=1)
    assert finite.sum() == len(R) - 3
    assert np.array_equal(got[finite].view(np.uint64), ref[finite].view(np.uint64))
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    H = np.zeros((20, 4, 4))
    H[:, :3, :3] = R[:20]
    np.testing.assert_array_equal(quaternions_xyzw(H[:, :3, :3]), quaternions_xyzw_numpy(R[:20]))
    assert quaternions_xyzw(np.empty((0, 3, 3))).shape == (0, 4)
    with pytest.raises(ValueError, match="out"):
        _kernels.quaternions(R[:2].copy(), np.empty(7))
    with pytest.raises(ValueError, match="R"):
        _kernels.quaternions(R[:2].copy(), np.empty((3, 4)))
    with pytest.raises(ValueError, match="format"):
        _kernels.quaternions(np.zeros((1, 3, 3), dtype=np.int64), np.empty((1, 4)))
    with pytest.raises(TypeError):
        _kernels.quaternions(R[:2].copy())
    with pytest.raises(IndexError):  # not (N, 3, 3): numpy's own error, not the kernel's
        quaternions_xyzw(np.eye(3))
