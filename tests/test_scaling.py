import numpy as np
import pytest
from conftest import random_box_qp

from drfctl.scaling import DelayRecovery, Feedforward, FlyWheel, QPScaler, ScalerStep
from drfctl.scaling.base import CycleState
from drfctl.stream import SimulatedStream


@pytest.fixture(scope="module")
def setup(robot, circle, params):
    stream = SimulatedStream(robot, circle, params, 0.85)
    return robot, stream, params


def kkt_residual(problem, x):
    """Largest violation of the KKT conditions of min 1/2 x'Px + c'x, x_l <= x <= x_u."""
    g = problem.P @ x + problem.c
    scale = max(1.0, float(np.abs(problem.c).max()))
    worst = 0.0
    for i in range(len(x)):
        at_lo = x[i] <= problem.x_l[i] + 1e-12
        at_up = x[i] >= problem.x_u[i] - 1e-12
        if at_lo and at_up:
            continue
        if at_lo:
            worst = max(worst, -g[i] / scale)  # gradient must point out of the box: g >= 0
        elif at_up:
            worst = max(worst, g[i] / scale)
        else:
            worst = max(worst, abs(g[i]) / scale)
    return worst


def states_along_nominal(robot, stream, n=12):
    """Cycle states on the nominal joint trajectory, moving at the nominal speed."""
    traj = stream.joint_trajectory
    ks = np.linspace(1, len(traj.q) - 2, n).astype(int)
    T = stream.sample_period
    for k in ks:
        yield CycleState(int(k), k * T, traj.q[k], traj.qdot[k], k * T, 1.0)


def test_unconstrained_cycle_follows_u_exactly(setup):
    robot, stream, params = setup
    scaler = QPScaler(robot, stream, params)
    # at rest at the start: nothing binds, the QP gives v = u and tracks the next setpoint
    state = CycleState(0, 0.0, stream.q_start, np.zeros(robot.dof), 0.0, 0.0)
    step = scaler.step(state, 1.0)
    assert step.gamma_dot == 1.0
    problem = scaler.build(state, 1.0)
    x = np.append(step.qdot, step.gamma_dot)
    # the tracking residual vanishes at the solution
    assert np.linalg.norm(problem.A @ x + problem.b) < 1e-9


def test_the_qp_is_the_sum_of_its_terms_and_leaves_them_as_they_were(setup):
    robot, stream, params = setup
    scaler = QPScaler(robot, stream, params)
    states = list(states_along_nominal(robot, stream, n=4))
    us = (1.0, 0.7, 1.3, 0.2)
    problems = [scaler.build(state, u) for state, u in zip(states, us, strict=True)]
    for problem in problems:  # each cycle's own sum, in the terms' order
        objectives = list(problem.objectives.values())
        assert list(problem.objectives) == ["tracking", "speed_ratio", "damping"]
        assert len(problem.objectives) == 3 and "damping" in problem.objectives
        want_P, want_c = objectives[0].P + objectives[1].P, objectives[0].c + objectives[1].c
        for obj in objectives[2:]:
            want_P, want_c = want_P + obj.P, want_c + obj.c
        np.testing.assert_array_equal(problem.P, want_P)
        np.testing.assert_array_equal(problem.c, want_c)
        # the constant P of a term is shared between cycles, so it cannot be written
        for name in ("speed_ratio", "damping"):
            with pytest.raises(ValueError, match="read-only"):
                problem.objectives[name].P[0, 0] = 1.0
    n = robot.dof
    ratio = problems[1].objectives["speed_ratio"]
    assert ratio.P[n, n] == params.R and ratio.c[n] == -params.R * 0.7
    damping = problems[2].objectives["damping"]
    np.testing.assert_array_equal(damping.c[:n], -(params.damping * states[2].qdot_prev))
    scaler.term("speed_ratio").R = 2.5 * params.R  # a term changed between cycles counts
    assert scaler.build(states[0], 1.0).objectives["speed_ratio"].P[n, n] == 2.5 * params.R


@pytest.mark.parametrize("robot_setup", ["setup", "panda_setup"])
def test_the_compiled_sum_and_box_build_the_generic_qp_to_the_bit(
    robot_setup, request, monkeypatch
):
    """The default terms' sum and the default limits' box compiled (one call each) against
    the generic sum and intersection: every array of the assembled QP the same bits (the
    panda's posture term added after the compiled sum), and the compiled one's terms read
    back (formed when read) as the generic one's."""
    from drfctl.limits import compiled as box_compiled
    from drfctl.scaling import qp

    robot, stream, params = request.getfixturevalue(robot_setup)
    scaler = QPScaler(robot, stream, params)
    assert [t.name for t in scaler.terms][2:] == (["posture"] if robot.dof > 6 else [])
    states = list(states_along_nominal(robot, stream, n=8))
    us = np.linspace(0.1, 1.8, len(states))
    fused = [scaler.build(state, float(u)) for state, u in zip(states, us, strict=True)]
    assert all(isinstance(p.objectives, qp.TermObjectives) for p in fused)
    monkeypatch.setattr(qp, "default_objective", lambda *args: None)
    monkeypatch.setattr(box_compiled, "_default_box", None)
    generic = [scaler.build(state, float(u)) for state, u in zip(states, us, strict=True)]
    assert all(isinstance(p.objectives, dict) for p in generic)
    for a, b in zip(fused, generic, strict=True):
        for name in ("P", "c", "x_l", "x_u", "A", "b"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert list(a.objectives) == list(b.objectives)
        for name, obj in b.objectives.items():
            np.testing.assert_array_equal(a.objectives[name].P, obj.P)
            np.testing.assert_array_equal(a.objectives[name].c, obj.c)


def test_qp_solution_meets_bounds_and_kkt_conditions(setup):
    robot, stream, params = setup
    scaler = QPScaler(robot, stream, params)
    for state in states_along_nominal(robot, stream):
        for u in (0.3, 1.0, 1.7):
            problem = scaler.build(state, u)
            x, status, _ = scaler.solve(problem)
            assert status == "solved"
            assert np.all(x >= problem.x_l) and np.all(x <= problem.x_u)
            assert kkt_residual(problem, x) < 1e-9
            # an independent solve on the same data: the unconstrained optimum, when it is
            # inside the box, must coincide with piqp's
            x_free = np.linalg.solve(problem.P, -problem.c)
            if np.all(x_free > problem.x_l) and np.all(x_free < problem.x_u):
                np.testing.assert_allclose(x, x_free, atol=1e-7)


def test_gamma_dot_never_exceeds_u_nor_the_end(setup):
    robot, stream, params = setup
    scaler = QPScaler(robot, stream, params)
    state = CycleState(10, 0.02, stream.q_start, np.zeros(robot.dof), stream.t_end - 1e-3, 1.0)
    problem = scaler.build(state, 1.5)
    assert problem.x_u[-1] == pytest.approx(min(params.gamma_dot_max, 1e-3 / params.T, 1.5))
    assert scaler.build(state, 0.4).x_u[-1] == pytest.approx(0.4)


class ToySaturation:
    """A scaler that can deliver at most gamma_dot = 0.5 (a pure saturation)."""

    def __init__(self):
        self.inputs = []

    def step(self, state, u):
        self.inputs.append(u)
        return ScalerStep(np.zeros(1), min(u, 0.5), "solved", 0.0)


def drive(controller, cycles, T):
    gamma = 0.0
    out = []
    for k in range(cycles):
        cmd = controller.step(CycleState(k, k * T, np.zeros(1), np.zeros(1), gamma, 0.0))
        out.append(cmd)
        gamma += cmd.gamma_dot * T
    return out


def test_drf_matches_a_hand_computation_of_eqs_6_and_7():
    # T = 0.01 s, K = 0.1, Kf = 100 (Kf T = 1), Ff = 2, gamma_dot = min(u, 0.5).
    # k=0: e=0, u_f=0, u=1, gamma_dot=0.5, window [-0.5]
    # k=1: e=0.005, u_f=-0.5, u=1+0.0005-0.5=0.5005, window [-0.5, -0.0005]
    # k=2: e=0.010, u_f=-0.5005, u=1+0.001-0.5005=0.5005, window [-0.0005, -0.0005]
    # k=3: e=0.015, u_f=-0.001, u=1+0.0015-0.001=1.0005 (the -0.5 has been forgotten)
    toy = ToySaturation()
    cmds = drive(DelayRecovery(toy, K=0.1, Ki=0.0, Kd=0.0, Kf=100.0, Ff=2, T=0.01), 4, 0.01)
    np.testing.assert_allclose([c.u for c in cmds], [1.0, 0.5005, 0.5005, 1.0005], atol=1e-12)
    np.testing.assert_allclose([c.u_f for c in cmds], [0.0, -0.5, -0.5005, -0.001], atol=1e-12)
    np.testing.assert_allclose([c.e_gamma for c in cmds], [0.0, 0.005, 0.01, 0.015], atol=1e-12)
    assert toy.inputs == [c.u for c in cmds]


def test_fb_gives_the_scaler_the_nominal_rate():
    toy = ToySaturation()
    cmds = drive(Feedforward(toy), 5, 0.01)
    assert [c.u for c in cmds] == [1.0] * 5
    assert [c.u_f for c in cmds] == [0.0] * 5


def test_flywheel_sums_exactly_the_last_ff_samples():
    fw = FlyWheel(Kf=10.0, Ff=3, T=0.1)  # gain 1
    for gd, u in [(1, 2), (1, 3), (1, 4), (1, 5)]:
        fw.push(gd, u)
    assert fw.value() == pytest.approx(-(2 + 3 + 4))


def test_pid_terms():
    from drfctl.scaling import PID

    pid = PID(K=2.0, Ki=10.0, Kd=0.5, T=0.1)
    assert pid(1.0) == pytest.approx(2.0 + 10.0 * 0.1 + 0.0)
    assert pid(3.0) == pytest.approx(6.0 + 10.0 * 0.4 + 0.5 * 20.0)


@pytest.fixture(scope="module")
def panda_setup(panda, panda_circle, params):
    """The Panda on its task slowly enough (t_end 3.5 s > t_plan 2.78 s) that nothing binds."""
    return panda, SimulatedStream(panda, panda_circle, params, 3.5), params


def test_posture_term_acts_only_in_the_null_space(panda_setup):
    from dataclasses import replace

    robot, stream, params = panda_setup
    with_posture = QPScaler(robot, stream, params)
    weak = QPScaler(robot, stream, replace(params, posture_weight=1e-9))
    traj = stream.joint_trajectory
    k = len(traj.q) // 3
    # moving on the nominal trajectory, pushed 2 mrad off it along the self-motion: the
    # posture term has something to pull at, and the pull fits in the acceleration box
    J = robot.jacobian(traj.q[k])
    null = np.linalg.svd(J)[2][-1]
    q = traj.q[k] + 2e-3 * null
    with_posture.term("posture").q_posture = traj.q[k]
    weak.term("posture").q_posture = traj.q[k]
    state = CycleState(k, k * 0.002, q, traj.qdot[k], k * 0.002, 1.0)
    a, b = with_posture.build(state, 1.0), weak.build(state, 1.0)
    n = robot.dof
    added = a.P[:n, :n] - b.P[:n, :n]
    J = robot.jacobian(q)
    # J and the added Hessian are orthogonal: the term never weighs a tool motion
    assert np.abs(J @ added).max() < 1e-6 * np.abs(added).max()
    assert np.linalg.matrix_rank(added, tol=1e-9) == n - 6
    # where nothing binds (slow u), both give the same tool motion, different self-motion
    xa, _, _ = with_posture.solve(a)
    xb, _, _ = weak.solve(b)
    np.testing.assert_allclose(J @ xa[:n], J @ xb[:n], atol=1e-6)
    assert np.abs(xa[:n] - xb[:n]).max() > 1e-3


def test_posture_weight_zero_is_refused_for_a_redundant_robot(panda_setup):
    from dataclasses import replace

    from drfctl.errors import ProfileError

    robot, stream, params = panda_setup
    with pytest.raises(ProfileError, match="posture_weight: must be > 0 for a robot with 7"):
        QPScaler(robot, stream, replace(params, posture_weight=0.0))


def test_speed_override_caps_gamma_dot_in_the_qp(setup):
    robot, stream, params = setup
    scaler = QPScaler(robot, stream, params)
    state = CycleState(0, 0.0, stream.q_start, np.zeros(robot.dof), 0.0, 0.0, None, 0.4)
    problem = scaler.build(state, 1.5)
    assert problem.x_u[-1] == 0.4
    step = scaler.step(state, 1.5)
    assert step.gamma_dot <= 0.4 + 1e-12 and step.gamma_dot_cap == 0.4
    lifted = CycleState(0, 0.0, stream.q_start, np.zeros(robot.dof), 0.0, 0.0, None, 1.0)
    assert scaler.build(lifted, 1.5).x_u[-1] == 1.5  # 1 lifts the cap: u (DRF) rules


# ------------------------------------------------------------------ exact QP solution


def piqp_solution(problem):
    import piqp

    solver = piqp.DenseSolver()
    solver.settings.verbose = False
    solver.settings.eps_abs = solver.settings.eps_rel = 1e-12
    P = np.asfortranarray(problem.P)
    solver.setup(P, problem.c, None, None, None, None, None, problem.x_l, problem.x_u)
    assert solver.solve() == piqp.PIQP_SOLVED
    return solver.result.x.copy()


def test_active_set_solution_is_the_qp_optimum_cross_checked_with_piqp():
    from drfctl.scaling.qp import ActiveSet, solve_on_active_set

    rng = np.random.default_rng(7)
    found = 0
    for _ in range(200):
        problem = random_box_qp(rng)
        n = len(problem.c)
        none = np.zeros(n, dtype=bool)
        result = solve_on_active_set(problem, ActiveSet.of(none, none), max_iter=20)
        if result is None:  # the active-set updates may cycle: then piqp solves the cycle
            continue
        found += 1
        x, active = result
        assert kkt_residual(problem, x) < 1e-10
        np.testing.assert_allclose(x, piqp_solution(problem), atol=1e-6)
        # the set it returns reproduces x exactly, in one solve
        again = solve_on_active_set(problem, active)
        assert again is not None and np.array_equal(again[0], x)
    assert found >= 190  # from no active bound, a few updates nearly always suffice


def test_a_wrong_active_set_is_rejected_not_returned():
    from drfctl.scaling.qp import ActiveSet, solve_on_active_set

    rng = np.random.default_rng(3)
    problem = random_box_qp(rng)
    _, active = solve_on_active_set(
        problem, ActiveSet.of(*(np.zeros(7, dtype=bool),) * 2), max_iter=20
    )
    # every bound fixed at its lower end: not optimal (unless it were), never accepted as is
    all_lo = ActiveSet.of(np.ones(7, dtype=bool), np.zeros(7, dtype=bool))
    assert not np.array_equal(all_lo.at_lo, active.at_lo)
    assert solve_on_active_set(problem, all_lo, max_iter=1) is None


def test_a_singular_reduced_system_is_never_accepted():
    from drfctl.scaling.qp import ActiveSet, QPProblem, solve_on_active_set

    P = np.zeros((3, 3))  # singular: the solve gives NaN, which no check passes
    problem = QPProblem(
        P, np.ones(3), -np.ones(3), np.ones(3), np.zeros((6, 3)), np.zeros(6), {}, {}, 1.0, 1.0
    )
    none = np.zeros(3, dtype=bool)
    assert solve_on_active_set(problem, ActiveSet.of(none, none), max_iter=1) is None


@pytest.mark.parametrize("method", ["fb", "drf"])
def test_warm_start_gives_the_same_run_as_piqp_every_cycle(robot, circle, params, method):
    """The warm start is an exact method, not an approximation: the same commands to the
    bit, with piqp called in only a few cycles."""
    from dataclasses import replace

    from drfctl.scaling import make_controller
    from drfctl.simulate import simulate

    traces, scalers = [], []
    for warm in (1, 0):
        p = replace(params, warm_start=warm)
        stream = SimulatedStream(robot, circle, p, 1.05)
        controller = make_controller(method, robot, stream, p)
        traces.append(simulate(robot, stream, controller, p))
        scalers.append(controller.scaler.inner)
    warm_trace, cold_trace = traces
    assert np.array_equal(warm_trace.qdot, cold_trace.qdot)
    assert np.array_equal(warm_trace.gamma_dot, cold_trace.gamma_dot)
    warm_scaler, cold_scaler = scalers
    assert cold_scaler.warm_hits == 0 and cold_scaler.piqp_solves == cold_trace.cycles
    assert warm_scaler.warm_hits + warm_scaler.piqp_solves == warm_trace.cycles
    assert warm_scaler.piqp_solves < 0.05 * warm_trace.cycles


def test_reported_tool_poses_are_every_steps_or_none():
    from drfctl.scaling.base import ScalerStep, reported_tool_poses

    q = np.zeros(3)
    posed = [ScalerStep(q, 1.0, "solved", 0.0, tool_position=np.full(3, float(k)),
                        tool_rotation=np.eye(3) * k) for k in range(4)]  # fmt: skip
    positions, rotations = reported_tool_poses(posed)
    assert positions.shape == (4, 3) and rotations.shape == (4, 3, 3)
    assert np.array_equal(positions[:, 0], [0, 1, 2, 3]) and rotations[2, 1, 1] == 2
    assert reported_tool_poses([*posed, ScalerStep(q, 1.0, "fallback", 0.0)]) is None
    assert reported_tool_poses([]) is None
