"""``drfctl profiles new``: robot profiles and starter tasks from URDFs nobody tuned for."""

import numpy as np
import pytest

from drfctl.cli import main
from drfctl.profiles import load_robot, load_scaling, load_task, resolve_urdf
from drfctl.profiles.new import ACCEL_PER_VEL
from drfctl.runner import run_case
from drfctl.spec import robot_params, task_robot
from drfctl.stream import SimulatedStream

ERD = "package://example-robot-data/robots/"
URDFS = {  # name -> (URDF in the example-robot-data wheel, tool frame or None: the default)
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", None),
}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("robots")
    out = {}
    for name, (ref, tool) in URDFS.items():
        urdf = resolve_urdf(ERD + ref, None, "test")
        argv = ["profiles", "new", "--urdf", str(urdf), "-o", str(folder / f"{name}.toml")]
        assert main([*argv, *(["--tool", tool] if tool else [])]) == 0
        out[name] = folder
    return out


def test_the_profile_takes_joints_and_limits_from_the_urdf(made, capsys):
    ur10 = load_robot(made["ur10"] / "ur10.toml")
    text = (made["ur10"] / "ur10.toml").read_text()
    assert f'urdf = "{ERD}ur_description/urdf/ur10_robot.urdf"' in text
    assert ur10.dof == 6 and ur10.joint_names[0] == "shoulder_pan_joint"
    assert ur10.tool_frame == "tool0" and "DEFAULT" in text
    assert np.allclose(ur10.limits.qddot_max, ACCEL_PER_VEL * ur10.limits.qdot_max)
    assert ur10.limits.qdot_max[0] == pytest.approx(2.16)  # the URDF's
    xarm = load_robot(made["xarm7"] / "xarm7.toml")
    assert xarm.dof == 7 and xarm.tool_frame == "link_eef"  # the default: the chain's end
    assert np.array_equal(xarm.q_posture, xarm.q_seed)
    for robot in (ur10, xarm):  # a well-conditioned seed, inside the limits with margin
        assert np.linalg.svd(robot.jacobian(robot.q_seed), compute_uv=False)[-1] > 0.05
        assert robot.within_limits(robot.q_seed)


@pytest.mark.parametrize("name", list(URDFS))
def test_starter_tasks_run_settled_within_the_limits_at_every_demand(made, name):
    """The acceptance of issue 14 on a short task: the three methods at lambda 1, 0.5 and
    0.3 of t_plan (T = 8 ms to keep it fast; README has the 2 ms table)."""
    for kind in ("circle", "pentagon"):
        task = load_task(made[name] / f"{name}-{kind}.toml")
        robot = load_robot(task_robot(task))
        params = robot_params(robot, "paper", ["T=0.008"])  # with the robot's own [scaling]
        assert params.track_accel == robot.scaling["track_accel"] < 2.0
        assert robot.name == name  # the task's robot key names the profile beside it
        t_plan = SimulatedStream(robot, task, params, 1.0).plan_check.t_plan
        for lam in (1.0, 0.5, 0.3) if kind == "circle" else (0.3,):
            for method in ("drf", "fb", "envelope"):
                res = run_case(robot, task, params, method, lam * t_plan)
                m, tr = res.metrics, res.trace
                assert m.peak_vel_ratio <= 1 + 1e-9 and m.peak_acc_ratio <= 1 + 1e-9
                lim = robot.limits
                assert np.all(tr.q_all >= lim.q_min - 1e-9) and np.all(tr.q_all <= lim.q_max + 1e-9)
                err = robot.pose_error(tr.q_final, res.stream.setpoint(tr.t_end).pose)
                assert np.linalg.norm(err[:3]) <= 1e-4 and np.linalg.norm(err[3:]) <= 1e-3
                assert np.max(np.abs(tr.qdot[-1])) <= params.rest_qdot and m.traversed


def test_bad_urdf_or_tool_is_one_line(tmp_path, capsys):
    assert main(["profiles", "new", "--urdf", str(tmp_path / "none.urdf")]) == 2
    assert (
        capsys.readouterr().err
        == f"drfctl: error: --urdf: {tmp_path / 'none.urdf'}: no such file\n"
    )
    urdf = resolve_urdf(ERD + URDFS["ur10"][0], None, "test")
    out = tmp_path / "r.toml"
    assert main(["profiles", "new", "--urdf", str(urdf), "--tool", "hand", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--tool: no frame 'hand'; frames are" in err
    assert not out.exists()
    assert main(["profiles", "new", "--urdf", str(urdf), "-o", str(out), "--tool", "tool0"]) == 0
    assert main(["profiles", "new", "--urdf", str(urdf), "-o", str(out), "--tool", "tool0"]) == 2
    assert "exists" in capsys.readouterr().err


def test_the_robots_own_scaling_sits_between_the_profile_and_set(made, tmp_path):
    robot = load_robot(made["ur10"] / "ur10.toml")
    own = robot.scaling
    assert set(own) == {"track_accel", "track_alpha", "planner_v_max", "planner_a_max"}
    paper = load_scaling("paper")
    p = robot_params(robot, "paper", [])
    assert (p.track_accel, p.planner_v_max) == (own["track_accel"], own["planner_v_max"])
    assert p.K == paper.K  # the rest: the scaling profile's
    assert robot_params(robot, "paper", ["track_accel=3"]).track_accel == 3.0
    text = (made["ur10"] / "ur10.toml").read_text().replace("track_accel =", "track_acel =")
    (tmp_path / "bad.toml").write_text(text.replace('urdf = "', 'urdf = "', 1))
    from drfctl.errors import ProfileError

    with pytest.raises(ProfileError, match=r"\[scaling\]: track_acel: unknown key"):
        load_robot(tmp_path / "bad.toml")
