import builtins
import io
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from drfctl.errors import ProfileError, UnknownProfileError
from drfctl.path import CartesianPath
from drfctl.profiles import (
    KINDS,
    bundled,
    load_override,
    load_robot,
    load_robot_text,
    load_scaling,
    load_scaling_text,
    load_task,
    load_task_text,
    override_from_toml_text,
    parse_set,
    profiles_dir,
    resolve,
)


def test_bundled_profiles_are_listed():
    assert set(bundled("robot")) == {"er3a-c60", "panda"}
    assert {"circle", "pentagon", "panda-circle"} <= set(bundled("task"))
    assert "paper" in bundled("scaling")
    assert set(bundled("override")) == {"step-0.3", "stop-and-go"}
    assert set(KINDS) == {"robot", "task", "scaling", "override", "sweep"}
    assert bundled("task")["circle"] == profiles_dir() / "tasks" / "circle.toml"


def test_paper_defaults_of_section_iv():
    p = load_scaling("paper")
    assert (p.K, p.Kf, p.Ff) == (0.1, 100.0, 125)
    assert p.T == 0.002
    assert p.gamma_dot_max > 1.0


def test_tasks_are_the_papers_poses(circle, pentagon):
    assert list(circle.poses) == ["X1", "X2", "X3", "X4", "X5"]
    assert [m.kind for m in circle.moves] == ["arc", "arc"]
    assert [(m.via, m.to) for m in circle.moves] == [("X2", "X3"), ("X4", "X5")]
    assert [m.kind for m in pentagon.moves] == ["line"] * 5
    assert list(pentagon.poses["X3"].position) == [0.311, 0.075, 0.368]


def test_every_task_pose_is_reachable_inside_the_limits(robot, circle, pentagon):
    for task in (circle, pentagon):
        for pose in task.poses.values():
            import pinocchio as pin

            res = robot.ik(pin.SE3(pose.rotation, pose.position))
            assert res.converged, pose.name


@pytest.fixture
def robot_copy(tmp_path):
    src = profiles_dir()
    shutil.copy(src / "er3a-c60.toml", tmp_path / "r.toml")
    (tmp_path / "urdf").mkdir()
    shutil.copy(src / "urdf" / "er3a-c60.urdf", tmp_path / "urdf" / "er3a-c60.urdf")
    return tmp_path / "r.toml"


def edit(path: Path, old: str, new: str) -> Path:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "key", "reason"),
    [
        ('tool_frame = "tool0"', 'tool_frame = "tool0"\ncolour = "red"', "colour", "unknown key"),
        ('tool_frame = "tool0"\n', "", "tool_frame", "missing"),
        ("qdot_max = [4.0,", "qdot_max = [-4.0,", "limits.qdot_max", "values must be > 0"),
        ("q_max = [2.91,", "q_max = [-3.0,", "limits.q_min", "joint_1: q_min -2.91 >= q_max"),
        ('urdf = "urdf/er3a-c60.urdf"', 'urdf = "urdf/nope.urdf"', "urdf", "file not found"),
        ('"joint_6"]', '"joint_7"]', "joints", "'joint_7' is not a movable joint of the URDF"),
        ('"joint_5", "joint_6"]', '"joint_6", "joint_5"]', "joints", "kinematic order"),
        ("q_seed = [", "locked = { joint_9 = 0.0 }\nq_seed = [", "locked.joint_9", "not a movable"),
        (
            "qddot_max = [20.0, 20.0, 22.0, 28.0, 28.0, 36.0]",
            "",
            "limits.qddot_max",
            "the URDF format has no such limit",
        ),
        ('tool_frame = "tool0"', 'tool_frame = "tool9"', "tool_frame", "not in the URDF"),
        ("q_seed = [0.0,", 'q_seed = ["a",', "q_seed", "must be a list of numbers"),
        ("qddot_max = [20.0, 20.0,", "qddot_max = [20.0,", "limits.qddot_max", "must have 6"),
    ],
)
def test_bad_robot_profiles_name_the_key(robot_copy, old, new, key, reason):
    edit(robot_copy, old, new)
    with pytest.raises(ProfileError) as info:
        load_robot(robot_copy)
    assert info.value.key == key
    assert reason in info.value.reason
    assert str(robot_copy) in str(info.value)


def test_malformed_toml_is_reported_with_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ProfileError, match="malformed TOML"):
        load_task(bad)


def test_unknown_profile_name_lists_the_bundled_ones():
    with pytest.raises(UnknownProfileError, match="circle, pentagon"):
        load_task("hexagon")


@pytest.fixture
def task_copy(tmp_path):
    dst = tmp_path / "t.toml"
    shutil.copy(profiles_dir() / "tasks" / "circle.toml", dst)
    return dst


@pytest.mark.parametrize(
    ("old", "new", "key", "reason"),
    [
        ('via = "X2"', 'via = "X9"', "moves[0].via", "unknown pose 'X9'"),
        ('type = "arc"', 'type = "spline"', "moves[0].type", "must be 'line' or 'arc'"),
        ('start = "X1"', 'start = "X0"', "start", "unknown pose"),
        (
            "X2 = [0.4, 0.2, 0.5, 5.0, -175.0, 5.0]",
            "X2 = [0.4, 0.2, 0.5]",
            "poses.X2",
            "must have 6 values",
        ),
        ('plane = "xy"', 'plane = "xw"', "plane", "must be one of"),
    ],
)
def test_bad_task_profiles_name_the_key(task_copy, old, new, key, reason):
    edit(task_copy, old, new)
    with pytest.raises(ProfileError) as info:
        load_task(task_copy)
    assert info.value.key == key
    assert reason in info.value.reason


def test_degenerate_arc_names_the_move(task_copy):
    edit(task_copy, "X2 = [0.4, 0.2, 0.5,", "X2 = [0.4, 0.0, 0.5,")  # collinear with X1, X3
    with pytest.raises(ProfileError, match=r"moves\[0\]: arc: the three points are collinear"):
        CartesianPath.from_task(load_task(task_copy))


def test_scaling_overrides_are_checked():
    assert load_scaling("paper", ["K=0.3", "Ff=50"]).K == 0.3
    for bad, message in [
        (["Kx=1"], "unknown key"),
        (["T=0"], "must be a finite number > 0, got '0'"),
        (["Ff=2.5"], "whole number"),
        (["K"], "expected key=value"),
        (["gamma_dot_max=0.5"], "must be >= 1"),
        (["Kf=-1"], "must be a finite number >= 0, got '-1'"),
    ]:
        with pytest.raises(ProfileError, match=message):
            load_scaling("paper", bad)
    assert parse_set(" Kf = 50") == ("Kf", 50.0)


def test_unknown_key_in_scaling_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("T = 0.002\nKff = 3\n")
    with pytest.raises(ProfileError) as info:
        load_scaling(f)
    assert info.value.key == "Kff"


def test_limits_left_out_are_taken_from_the_urdf(robot_copy, robot):
    text = robot_copy.read_text()
    for key in ("q_max", "q_min", "qdot_max"):
        text = "\n".join(line for line in text.splitlines() if not line.startswith(key))
    robot_copy.write_text(text)
    from_urdf = load_robot(robot_copy)
    np.testing.assert_array_equal(from_urdf.limits.q_min, robot.limits.q_min)
    np.testing.assert_array_equal(from_urdf.limits.q_max, robot.limits.q_max)
    np.testing.assert_array_equal(from_urdf.limits.qdot_max, robot.limits.qdot_max)
    assert from_urdf.limits.qdddot_max is None


def test_a_limit_neither_in_the_profile_nor_the_urdf_is_named(robot_copy):
    urdf = robot_copy.parent / "urdf" / "er3a-c60.urdf"
    # joint_3's velocity limit 0: urdfdom requires the attribute, 0 states no limit
    urdf.write_text(urdf.read_text().replace(' velocity="4.3"', ' velocity="0"'))
    edit(robot_copy, "qdot_max = [4.0, 4.0, 4.3, 5.5, 5.5, 7.3]", "")
    with pytest.raises(ProfileError) as info:
        load_robot(robot_copy)
    assert info.value.key == "limits.qdot_max"
    assert "the URDF has none for joint_3" in info.value.reason


def test_jerk_limits_are_read_and_checked(robot_copy):
    edit(robot_copy, "[limits]\n", "[limits]\nqdddot_max = [500, 500, 500, 500, 500, 500]\n")
    assert load_robot(robot_copy).limits.qdddot_max.tolist() == [500.0] * 6
    edit(robot_copy, "qdddot_max = [500,", "qdddot_max = [-500,")
    with pytest.raises(ProfileError, match=r"limits\.qdddot_max: values must be > 0"):
        load_robot(robot_copy)


def test_package_urdf_is_found_inside_the_installed_wheel(panda):
    import importlib.metadata

    dist = importlib.metadata.distribution("example-robot-data")
    assert panda.urdf_path.is_file()
    assert panda.urdf_path.is_relative_to(Path(str(dist.locate_file(""))))
    assert panda.urdf_path.name == "panda.urdf"


@pytest.mark.parametrize(
    ("ref", "reason"),
    [
        ("package://no-such-dist/robots/x.urdf", "package 'no-such-dist' is not installed"),
        ("package://example-robot-data/robots/nope.urdf", "no file 'robots/nope.urdf'"),
    ],
)
def test_bad_package_urdf_is_named(tmp_path, ref, reason):
    text = (profiles_dir() / "panda.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(
        text.replace("package://example-robot-data/robots/panda_description/urdf/panda.urdf", ref)
    )
    with pytest.raises(ProfileError) as info:
        load_robot(path)
    assert info.value.key == "urdf" and reason in info.value.reason


def test_joints_left_out_are_locked_where_the_profile_says(tmp_path, panda):
    text = (profiles_dir() / "panda.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(text.replace("panda_finger_joint1 = 0.0", "panda_finger_joint1 = 0.04"))
    # the finger is not in the tool's chain: the hand TCP does not move, the model has 7 dof
    opened = load_robot(path)
    assert opened.dof == 7 and opened.joint_names == panda.joint_names
    q = panda.q_seed
    assert opened.fk(q).isApprox(panda.fk(q), 1e-12)
    path.write_text(text.replace("panda_finger_joint1 = 0.0", "panda_joint7 = 0.0"))
    with pytest.raises(ProfileError, match=r"locked\.panda_joint7: not a movable joint left out"):
        load_robot(path)


def test_locked_values_outside_the_urdf_limits_and_too_few_joints_are_refused(tmp_path):
    text = (profiles_dir() / "panda.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text(text.replace("panda_finger_joint1 = 0.0", "panda_finger_joint1 = 0.5"))
    with pytest.raises(ProfileError, match=r"locked\.panda_finger_joint1: 0\.5 is outside"):
        load_robot(path)
    five = text.replace('"panda_joint5", "panda_joint6", "panda_joint7",', '"panda_joint5",')
    path.write_text(five)
    with pytest.raises(ProfileError, match="5 joints: tracking a tool pose"):
        load_robot(path)


# ---------------------------------------------------------------- loaders that take text


def assert_same_robot(a, b) -> None:
    assert (a.name, a.tool_frame, a.joint_names, a.dof) == (
        b.name,
        b.tool_frame,
        b.joint_names,
        b.dof,
    )
    for key in ("q_min", "q_max", "qdot_max", "qddot_max", "qdddot_max"):
        x, y = getattr(a.limits, key), getattr(b.limits, key)
        assert (x is None) == (y is None), key
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=key)
    np.testing.assert_array_equal(a.q_seed, b.q_seed)
    assert (a.q_posture is None) == (b.q_posture is None)
    if a.q_posture is not None:
        np.testing.assert_array_equal(a.q_posture, b.q_posture)
    assert (a.profile_text, a.urdf_bytes, a.urdf_name) == (
        b.profile_text,
        b.urdf_bytes,
        b.urdf_name,
    )


@pytest.mark.parametrize("name", sorted(bundled("robot")))
def test_robot_text_loader_equals_the_path_loader(name):
    path = bundled("robot")[name]
    text = path.read_text()
    from_path = load_robot(name)
    assert from_path.profile_text == text and from_path.source == str(path)
    assert from_path.urdf_bytes == from_path.urdf_path.read_bytes()
    assert from_path.urdf_name == from_path.urdf_path.name == f"{name}.urdf"
    from_text = load_robot_text(text, str(path), base_dir=path.parent)
    assert_same_robot(from_path, from_text)
    assert from_text.source == str(path) and from_text.urdf_path == from_path.urdf_path
    # the URDF as bytes: the profile's urdf key only names it, no file is looked for
    from_bytes = load_robot_text(text, "embedded", urdf=from_path.urdf_bytes)
    assert_same_robot(from_path, from_bytes)
    assert from_bytes.urdf_path is None and from_bytes.source == "embedded"


def test_the_bundled_urdf_is_kept_byte_for_byte(robot):
    assert robot.urdf_bytes == (profiles_dir() / "urdf" / "er3a-c60.urdf").read_bytes()
    assert robot.profile_text == (profiles_dir() / "er3a-c60.toml").read_text()


def test_a_robot_from_text_and_bytes_needs_none_of_its_files(tmp_path, rng):
    (tmp_path / "urdf").mkdir()
    shutil.copy(profiles_dir() / "er3a-c60.toml", tmp_path / "arm.toml")
    shutil.copy(profiles_dir() / "urdf" / "er3a-c60.urdf", tmp_path / "urdf" / "er3a-c60.urdf")
    original = load_robot(tmp_path / "arm.toml")
    text, urdf = original.profile_text, original.urdf_bytes
    shutil.rmtree(tmp_path)
    with pytest.raises(ProfileError, match="file not found"):
        load_robot_text(text, "arm", base_dir=tmp_path)  # the files are really gone
    again = load_robot_text(text, "log.mcap", urdf=urdf)
    lo, hi = original.limits.q_min, original.limits.q_max
    qs = np.vstack([original.q_seed, np.zeros(6), lo + (hi - lo) * rng.random((5, 6))])
    for a, b in zip(original.tool_poses(qs), again.tool_poses(qs), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert again.urdf_name == "er3a-c60.urdf"


def test_a_package_urdf_given_as_bytes_needs_no_package(panda):
    # the profile names a distribution that is not installed; the bytes are the URDF
    text = panda.profile_text.replace("package://example-robot-data/", "package://no-such-dist/")
    with pytest.raises(ProfileError, match="'no-such-dist' is not installed"):
        load_robot_text(text)
    again = load_robot_text(text, "log.mcap", urdf=panda.urdf_bytes)
    assert again.urdf_name == "panda.urdf" and again.dof == 7
    q = panda.q_seed
    np.testing.assert_allclose(again.fk(q).homogeneous, panda.fk(q).homogeneous, atol=1e-12)


def test_bad_urdf_bytes_are_named_by_the_urdf_name(robot):
    with pytest.raises(ProfileError) as info:
        load_robot_text(robot.profile_text, "log.mcap", urdf=b"<robot><link></robot>")
    assert info.value.key == "urdf" and info.value.source == "log.mcap"
    assert info.value.reason.startswith("er3a-c60.urdf is not valid XML: mismatched tag")
    with pytest.raises(ProfileError, match=r"^log\.mcap: urdf: cannot parse er3a-c60\.urdf"):
        load_robot_text(robot.profile_text, "log.mcap", urdf=b"<robot name='x'/>")


@pytest.mark.parametrize("name", sorted(bundled("task")))
def test_task_text_loader_equals_the_path_loader(name):
    path = bundled("task")[name]
    text = path.read_text()
    a, b = load_task(name), load_task_text(text, str(path))
    assert a.text == b.text == text and a.source == b.source == str(path)
    fields = ("name", "description", "robot", "plane", "start", "moves", "t_end")
    assert [getattr(a, f) for f in fields] == [getattr(b, f) for f in fields]
    assert list(a.poses) == list(b.poses) and len(a.poses) >= 2
    for key, pose in a.poses.items():
        np.testing.assert_array_equal(pose.position, b.poses[key].position)
        np.testing.assert_array_equal(pose.rotation, b.poses[key].rotation)


def test_text_loaders_name_the_given_source():
    with pytest.raises(ProfileError, match=r"^<task profile>: malformed TOML"):
        load_task_text("name = \n")
    with pytest.raises(ProfileError, match=r"^<robot profile>: name: missing"):
        load_robot_text("")
    with pytest.raises(ProfileError, match=r"^mine: Kff: unknown key \(did you mean 'Kf'\?\)"):
        load_scaling_text("Kff = 3\n", "mine")


@pytest.mark.parametrize("name", sorted(bundled("scaling")))
def test_scaling_text_loader_equals_the_path_loader(name):
    path = bundled("scaling")[name]
    assert load_scaling(name) == load_scaling_text(path.read_text(), str(path))
    with_sets = load_scaling_text(path.read_text(), str(path), ["K=0.25", "Ff=7"])
    assert (with_sets.K, with_sets.Ff) == (0.25, 7)
    assert with_sets == load_scaling(name, ["K=0.25", "Ff=7"])


@pytest.mark.parametrize("name", sorted(bundled("override")))
def test_override_text_loader_equals_the_path_loader(name):
    path = bundled("override")[name]
    a, b = load_override(name), override_from_toml_text(path.read_text(), str(path))
    assert a.name == b.name == name
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.values, b.values)


class FileWrittenError(Exception):
    """A text loader tried to create or write a file."""


@pytest.fixture
def no_file_writes(monkeypatch, tmp_path):
    """Every Python route to a new file fails; TMPDIR is an empty folder checked after."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))

    def refuse(*args, **kwargs):
        raise FileWrittenError(args)

    for name in ("mkstemp", "mkdtemp", "TemporaryDirectory", "NamedTemporaryFile", "TemporaryFile"):
        monkeypatch.setattr(tempfile, name, refuse)
    monkeypatch.setattr(Path, "write_text", refuse)
    monkeypatch.setattr(Path, "write_bytes", refuse)
    real_open, real_os_open = builtins.open, os.open

    def guarded_open(file, mode="r", *args, **kwargs):
        if file != os.devnull and isinstance(file, str | Path) and set(mode) & set("wax+"):
            raise FileWrittenError(file, mode)
        return real_open(file, mode, *args, **kwargs)

    def guarded_os_open(path, flags, *args, **kwargs):
        if path != os.devnull and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            raise FileWrittenError(path, flags)
        return real_os_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", guarded_open)
    monkeypatch.setattr(io, "open", guarded_open)
    monkeypatch.setattr(os, "open", guarded_os_open)
    yield tmp
    assert list(tmp.iterdir()) == []


def test_loading_from_text_writes_no_file(no_file_writes, robot, panda, circle):
    # the guard works: each way of making a file is refused
    with pytest.raises(FileWrittenError):
        tempfile.mkstemp()
    with pytest.raises(FileWrittenError):
        open(no_file_writes / "x.urdf", "wb")  # noqa: SIM115
    with pytest.raises(FileWrittenError):
        os.open(no_file_writes / "x.urdf", os.O_WRONLY | os.O_CREAT)
    for arm in (robot, panda):
        again = load_robot_text(arm.profile_text, "log.mcap", urdf=arm.urdf_bytes)
        assert again.joint_names == arm.joint_names
    assert load_task_text(circle.text, "log.mcap").poses.keys() == circle.poses.keys()
    assert load_scaling_text("K = 0.5\n", "log.mcap").K == 0.5
    ov = override_from_toml_text('name = "x"\npoints = [[0.5, 0.2]]\n', "log.mcap")
    assert ov.at(0.6) == 0.2


# ---------------------------------------------------------------- name-or-path resolution


def test_a_folder_named_like_a_bundled_profile_does_not_shadow_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("circle", "paper", "er3a-c60", "step-0.3"):
        (tmp_path / name).mkdir()
    assert load_task("circle").source == str(profiles_dir() / "tasks" / "circle.toml")
    assert load_scaling("paper").Ff == 125
    assert load_robot("er3a-c60").source == str(profiles_dir() / "er3a-c60.toml")
    assert load_override("step-0.3").as_rows() == [(0.5, 0.3), (1.5, 1.0)]
    # a folder that is no bundled name is an unknown name, not a file to read
    (tmp_path / "hexagon").mkdir()
    with pytest.raises(UnknownProfileError) as info:
        load_task("hexagon")
    assert info.value.kind == "task" and info.value.name == "hexagon"
    assert info.value.available == list(bundled("task"))


def test_a_path_is_a_file_or_ends_in_the_kinds_suffix(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(profiles_dir() / "tasks" / "circle.toml", tmp_path / "mine")
    assert resolve("task", "mine") == Path("mine")  # a file without a suffix is a path
    assert load_task("mine").source == "mine"
    for kind, name in [("task", "nope.toml"), ("override", "nope.csv"), ("robot", "x.TOML")]:
        with pytest.raises(ProfileError) as info:
            resolve(kind, name)
        assert (info.value.source, info.value.key, info.value.reason) == (
            name,
            None,
            "no such file",
        )
    (tmp_path / "circle.toml").mkdir()  # a folder with a profile's name is no profile file
    with pytest.raises(ProfileError, match=r"^circle\.toml: no such file$"):
        load_task("circle.toml")
    with pytest.raises(UnknownProfileError, match=r"bundled overrides are step-0\.3, stop-and-go"):
        resolve("override", "stepp-0.3")


@pytest.mark.parametrize("module", ["drfctl.params", "drfctl.task", "drfctl.override"])
def test_value_types_import_no_loader(module):
    code = (
        f"import sys, {module}; "
        "print(sorted(m for m in ('tomllib', 'pinocchio', 'drfctl.profiles', 'drfctl.robot') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ------------------------------------------------------------------ profiles show, robot key
@pytest.mark.parametrize("name", ["circle", "pentagon", "panda-circle", "er3a-c60", "panda"])
def test_profiles_show_prints_a_valid_profile_as_resolved(tmp_path, capsys, name):
    from drfctl.cli import main

    assert main(["profiles", "show", name]) == 0
    text = capsys.readouterr().out
    copy = tmp_path / f"{name}.toml"
    copy.write_text(text)
    if name in ("er3a-c60", "panda"):
        a, b = load_robot(name), load_robot(copy)
        for key in ("q_min", "q_max", "qdot_max", "qddot_max"):
            assert np.array_equal(getattr(a.limits, key), getattr(b.limits, key))
        assert "qdot_max" in text and np.array_equal(a.q_seed, b.q_seed)
        assert a.fk(a.q_seed).isApprox(b.fk(b.q_seed), 0.0)
    else:
        a, b = load_task(name), load_task(copy)
        assert [m for m in a.moves] == [m for m in b.moves] and a.start == b.start
        for k, pose in a.poses.items():  # orientations included
            assert np.array_equal(pose.position, b.poses[k].position)
            assert np.array_equal(pose.rotation, b.poses[k].rotation)
    assert main(["profiles", "show", name, "--json"]) == 0
    assert '"kind"' in capsys.readouterr().out


def test_profiles_show_writes_orientations_of_poses_built_in_code():
    from drfctl.rotations import euler_xyz_deg, euler_xyz_deg_of

    for angles in ([5.0, -175.0, 5.0], [30.0, 20.0, -10.0], [0.0, 90.0, 0.0]):
        R = euler_xyz_deg(np.array(angles))
        assert np.allclose(euler_xyz_deg(euler_xyz_deg_of(R)), R, atol=1e-12)


def test_a_tasks_robot_key_may_name_a_profile_file_beside_it(tmp_path, capsys):
    from drfctl.cli import main

    data = Path(__file__).parent / "data" / "robots"
    shutil.copy(data / "ur5.toml", tmp_path / "my-ur5.toml")
    text = (data / "ur5-circle.toml").read_text().replace('robot = "ur5"', 'robot = "my-ur5.toml"')
    (tmp_path / "t.toml").write_text(text)
    argv = ["run", "--task", str(tmp_path / "t.toml"), "--t-end", "3", "--set", "T=0.008"]
    assert main([*argv, "--json"]) == 0
    assert '"robot": "ur5"' in capsys.readouterr().out
    assert main([*argv, "--robot", "er3a-c60", "--method", "none", "--json"]) in (0, 2)
    assert "--robot er3a-c60 replaces the robot of task ur5-circle (my-ur5.toml)" in (
        capsys.readouterr().err
    )
    (tmp_path / "t.toml").write_text(text.replace("my-ur5.toml", "nothere.toml"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "t.toml: robot: 'nothere.toml' is neither a bundled robot" in err
