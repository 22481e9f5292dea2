"""The disk cache: keys by content, entries checked before use, results to the bit."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from drfctl import cache, planner
from drfctl.profiles import load_robot_text
from drfctl.scaling import envelope
from drfctl.stream import SimulatedStream
from drfctl.topp import time_optimal


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A cache folder of the test's own."""
    where = tmp_path / "cache"
    monkeypatch.setenv(cache.CACHE_ENV, str(where))
    return where


@pytest.fixture
def fresh_process(monkeypatch):
    """The per-process caches emptied for the test (the disk cache alone serves)."""
    monkeypatch.setattr(planner, "_UNIT_PATHS", {})
    monkeypatch.setattr(envelope, "_CACHE", {})


def _no_ik(*args, **kwargs):
    raise AssertionError("computed, not read from the cache")


def test_cache_dir_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert cache.cache_dir() == tmp_path
    for off in ("off", "OFF", ""):
        monkeypatch.setenv(cache.CACHE_ENV, off)
        assert cache.cache_dir() is None
    monkeypatch.delenv(cache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "drfctl"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.cache_dir() == tmp_path / "home" / ".cache" / "drfctl"
    monkeypatch.setattr(os.path, "expanduser", lambda path: path)  # no home to be found
    assert cache.cache_dir() is None


def test_digest_tells_types_and_values_apart():
    parts = [
        b"1",
        "1",
        1,
        1.0,
        True,
        None,
        np.array([1.0]),
        np.array([1]),
        np.array([[1.0]]),
        ("1",),
        ("1", "1"),
        -0.0,
        0.0,
    ]
    digests = {cache.digest(p) for p in parts}
    assert len(digests) == len(parts)
    assert cache.digest(("a", "bc")) != cache.digest(("ab", "c"))
    assert cache.digest(np.arange(6.0).reshape(2, 3)) == cache.digest(
        np.asfortranarray(np.arange(6.0).reshape(2, 3))
    )
    with pytest.raises(TypeError, match="dict"):
        cache.digest({"a": 1})


def test_code_digest_is_stable_and_names_entries():
    assert cache.code_digest() == cache.code_digest()
    assert len(cache.code_digest()) == 64


def test_no_cache_where_the_code_cannot_be_read(folder, monkeypatch, tmp_path):
    monkeypatch.setattr(cache, "_PACKAGE", tmp_path / "not the package")  # a zip install
    cache.code_digest.cache_clear()
    try:
        assert cache.code_digest() is None
        cache.store("kind", "key", np.arange(2.0))
        assert cache.load("kind", "key", 2) is None and not folder.exists()
    finally:
        monkeypatch.undo()
        cache.code_digest.cache_clear()
    assert cache.code_digest() is not None


def test_an_entry_changes_name_with_the_code(folder, monkeypatch):
    cache.store("kind", "key", np.arange(3.0))
    assert cache.load("kind", "key", 3) is not None
    monkeypatch.setattr(cache, "code_digest", lambda: "another build")
    assert cache.load("kind", "key", 3) is None


def test_distribution_names_an_installed_one_without_importing_it():
    assert cache.distribution("toppra").startswith("toppra-0.")
    assert cache.distribution("no-such-distribution") == "no-such-distribution-absent"


def test_store_and_load_to_the_bit(folder):
    values = np.array([np.pi, -0.0, 1e-300, np.nextafter(1.0, 2.0)])
    cache.store("kind", "key", values)
    got = cache.load("kind", "key", 4)
    assert got.tobytes() == values.tobytes()
    assert not got.flags.writeable
    assert cache.load("kind", "other key", 4) is None
    assert cache.load("other kind", "key", 4) is None
    assert cache.load("kind", "key", 5) is None  # not the length asked for
    stored = cache.load("kind", "key", 4)
    assert stored is not None and [p.suffix for p in folder.iterdir()] == [".npy"]


def test_nothing_kept_where_the_cache_is_off(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    monkeypatch.chdir(tmp_path)
    cache.store("kind", "key", np.arange(3.0))
    assert cache.load("kind", "key", 3) is None
    assert list(tmp_path.iterdir()) == []


def test_a_folder_that_cannot_be_written_costs_nothing_but_the_entry(tmp_path, monkeypatch):
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(cache.CACHE_ENV, str(blocker / "cache"))
    cache.store("kind", "key", np.arange(3.0))  # no error
    assert cache.load("kind", "key", 3) is None


def _entry(folder):
    (path,) = folder.iterdir()
    return path


@pytest.mark.parametrize(
    "damage",
    [
        "truncated",
        "text",
        "npz",
        "object",
        "float32",
        "2-d",
        "nan",
        "too large",
    ],
)
def test_a_damaged_entry_is_not_used_and_is_replaced(folder, damage):
    values = np.arange(4.0)
    cache.store("kind", "key", values)
    path = _entry(folder)
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:-5])
    elif damage == "text":
        path.write_text("not an array")
    elif damage == "npz":
        with open(path, "wb") as f:
            np.savez(f, a=values)
    elif damage == "object":
        with open(path, "wb") as f:
            np.save(f, np.array([1, "x", None], dtype=object), allow_pickle=True)
    elif damage == "float32":
        with open(path, "wb") as f:
            np.save(f, values.astype(np.float32))
    elif damage == "2-d":
        with open(path, "wb") as f:
            np.save(f, values.reshape(2, 2))
    elif damage == "nan":
        with open(path, "wb") as f:
            np.save(f, np.array([0.0, np.nan, 2.0, 3.0]))
    elif damage == "too large":
        with open(path, "wb") as f:
            np.save(f, np.zeros(4 + 1024))
    assert cache.load("kind", "key", 4) is None
    cache.store("kind", "key", values)  # the caller's recomputation replaces it
    assert cache.load("kind", "key", 4).tobytes() == values.tobytes()
    assert len(list(folder.iterdir())) == 1  # no temporary file left


def test_a_fifo_under_the_name_is_not_read(folder):
    cache.store("kind", "key", np.arange(4.0))
    path = _entry(folder)
    path.unlink()
    os.mkfifo(path)  # np.load would wait for a writer forever
    assert cache.load("kind", "key", 4) is None


def test_the_least_recently_used_entries_are_evicted(folder, monkeypatch):
    monkeypatch.setattr(cache, "MAX_ENTRIES", 3)
    for i in range(3):
        cache.store("kind", f"key {i}", np.arange(2.0))
        os.utime(_named(folder, i), (1000.0 + i, 1000.0 + i))  # in this order
    assert cache.load("kind", "key 0", 2) is not None  # used: now the most recent
    cache.store("kind", "key 3", np.arange(2.0))
    assert cache.load("kind", "key 1", 2) is None  # the least recently used, gone
    for i in (0, 2, 3):
        assert cache.load("kind", f"key {i}", 2) is not None
    assert len(list(folder.iterdir())) == 3


def test_the_folder_keeps_within_its_bytes(folder, monkeypatch):
    monkeypatch.setattr(cache, "MAX_FOLDER_BYTES", 3000)
    for i in range(3):  # ~1.1 kB each: the third is one too many
        cache.store("kind", f"key {i}", np.arange(128.0))
        os.utime(_named(folder, i), (1000.0 + i, 1000.0 + i))
    cache.store("kind", "key 3", np.arange(128.0))
    kept = [i for i in range(4) if cache.load("kind", f"key {i}", 128) is not None]
    assert kept == [2, 3]  # the most recently used that fit
    assert sum(p.stat().st_size for p in folder.iterdir()) <= 3000


def test_stale_temporary_files_are_removed(folder):
    folder.mkdir()
    stale, fresh = folder / ".kind-killed.tmp", folder / ".kind-writing.tmp"
    for f in (stale, fresh):
        f.write_bytes(b"partial")
    os.utime(stale, (1000.0, 1000.0))
    cache.store("kind", "key", np.arange(2.0))
    assert not stale.exists() and fresh.exists()


def test_only_the_caches_own_files_are_ever_removed(folder, monkeypatch):
    """DRFCTL_CACHE_DIR may name a folder shared with other files: eviction touches only
    names of the cache's own making, however old or many the others are."""
    monkeypatch.setattr(cache, "MAX_ENTRIES", 1)
    folder.mkdir()
    others = [folder / n for n in ("data.npy", "x.tmp", ".hidden.tmp", "kind-abc.npy")]
    for f in others:
        f.write_bytes(b"the user's")
        os.utime(f, (1000.0, 1000.0))
    cache.store("kind", "key 1", np.arange(2.0))
    cache.store("kind", "key 2", np.arange(2.0))
    assert all(f.exists() for f in others)
    assert cache.load("kind", "key 2", 2) is not None and cache.load("kind", "key 1", 2) is None


def _named(folder, i):
    return cache._entry("kind", f"key {i}")


def test_non_finite_values_may_be_asked_for(folder):
    cache.store("kind", "key", np.array([np.inf, 1.0]))
    assert cache.load("kind", "key", 2) is None
    assert np.isinf(cache.load("kind", "key", 2, finite=False)[0])


# --- what is kept: the unit joint path, the envelope, the time-optimal bound -------------


def _arrays(traj):
    return [a.tobytes() for a in (traj.gamma, traj.q, traj.qdot, traj.qddot)]


def test_the_plan_check_read_from_the_cache_is_the_computed_one(
    robot, circle, params, folder, fresh_process, monkeypatch
):
    computed = SimulatedStream(robot, circle, params, 0.85)
    check, traj = computed.plan_check, computed.plan_trajectory
    assert len(list(folder.iterdir())) == 1
    monkeypatch.setattr(planner, "_UNIT_PATHS", {})
    monkeypatch.setattr(planner, "nominal_joint_trajectory", _no_ik)
    for t_end in (0.85, 2.0):  # one entry for every t_end (eq. 9)
        read = SimulatedStream(robot, circle, params, t_end)
        assert read.plan_check.peak_vel_ratio == pytest.approx(check.peak_vel_ratio * 0.85 / t_end)
    read = SimulatedStream(robot, circle, params, 0.85)
    assert read.plan_check == check
    assert _arrays(read.plan_trajectory) == _arrays(traj)


def test_without_the_cache_the_plan_check_is_the_same(robot, circle, params, folder, monkeypatch):
    with_cache = SimulatedStream(robot, circle, params, 0.85)
    kept = with_cache.plan_check, with_cache.plan_trajectory
    monkeypatch.setattr(planner, "_UNIT_PATHS", {})
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    plain = SimulatedStream(robot, circle, params, 0.85)
    assert plain.plan_check == kept[0]
    assert _arrays(plain.plan_trajectory) == _arrays(kept[1])


def _robot_with(robot, **limits):
    """The bundled robot again, from its own profile and URDF, with other limits."""
    copy = load_robot_text(robot.profile_text, robot.source, urdf=robot.urdf_bytes)
    copy.limits = dataclasses.replace(copy.limits, **limits)
    return copy


def test_the_key_changes_with_every_input(robot, circle, pentagon, params):
    base = SimulatedStream(robot, circle, params, 0.85).plan_digest
    assert base is not None
    assert SimulatedStream(robot, circle, params, 2.0).plan_digest == base  # eq. 9
    again = load_robot_text(robot.profile_text, robot.source, urdf=robot.urdf_bytes)
    assert SimulatedStream(again, circle, params, 0.85).plan_digest == base
    slower = dataclasses.replace(params, planner_v_max=params.planner_v_max * 0.9)
    gentler = dataclasses.replace(params, planner_a_max=params.planner_a_max * 0.9)
    wider = _robot_with(robot, q_max=robot.limits.q_max + 1e-9)
    faster = _robot_with(robot, qdot_max=robot.limits.qdot_max * 2)
    others = [
        SimulatedStream(robot, pentagon, params, 0.85),
        SimulatedStream(robot, dataclasses.replace(circle, plane="other"), params, 0.85),
        SimulatedStream(robot, circle, slower, 0.85),
        SimulatedStream(robot, circle, gentler, 0.85),
        SimulatedStream(wider, circle, params, 0.85),
        SimulatedStream(faster, circle, params, 0.85),
    ]
    moved = dict(circle.poses)
    first = next(iter(moved))
    pose = moved[first]
    moved[first] = dataclasses.replace(pose, position=pose.position + np.array([0.0, 0.0, 1e-6]))
    others.append(SimulatedStream(robot, dataclasses.replace(circle, poses=moved), params, 0.85))
    digests = [s.plan_digest for s in others]
    assert base not in digests and len(set(digests)) == len(digests)


def test_the_key_changes_with_the_urdf(robot):
    urdf = robot.urdf_bytes.replace(b"<robot", b"<!-- another file -->\n<robot", 1)
    assert urdf != robot.urdf_bytes
    other = load_robot_text(robot.profile_text, robot.source, urdf=urdf)
    assert other.content_key != robot.content_key


def test_a_robot_built_from_a_model_alone_is_not_kept(robot, circle, params, folder):
    from drfctl.robot import Robot

    bare = Robot("bare", robot.model, robot.tool_frame, robot.limits, robot.q_seed)
    assert bare.content_key is None
    stream = SimulatedStream(bare, circle, params, 0.85)
    assert stream.plan_digest is None
    stream.plan_check  # noqa: B018
    assert not folder.exists() or list(folder.iterdir()) == []


def test_the_envelope_read_from_the_cache_is_the_computed_one(
    robot, circle, params, folder, fresh_process, monkeypatch
):
    stream = SimulatedStream(robot, circle, params, 0.85)
    computed = envelope.stream_envelope(robot, stream, params.envelope_margin)
    kinds = sorted(p.name.split("-")[0] for p in folder.iterdir())
    assert kinds == ["envelope", "joint"]
    monkeypatch.setattr(envelope, "_CACHE", {})
    monkeypatch.setattr(planner, "_UNIT_PATHS", {})
    monkeypatch.setattr(planner, "nominal_joint_trajectory", _no_ik)
    monkeypatch.setattr(envelope, "compute_envelope", _no_ik)
    read = envelope.stream_envelope(robot, stream, params.envelope_margin)
    for name in ("gamma", "v_max", "dq", "ddq", "qdot_max", "qddot_max"):
        assert getattr(read, name).tobytes() == getattr(computed, name).tobytes(), name
    assert read.t_end == computed.t_end
    other_margin = envelope.planner_envelope  # another margin is another entry
    with pytest.raises(AssertionError, match="computed"):
        monkeypatch.setattr(envelope, "_CACHE", {})
        other_margin(
            robot,
            stream.planner,
            stream.q_start,
            params.envelope_margin + 0.01,
            stream.plan_key,
            (robot, circle),
            stream.plan_digest,
        )


def test_a_negative_envelope_entry_is_recomputed(robot, circle, params, folder, fresh_process):
    stream = SimulatedStream(robot, circle, params, 0.85)
    computed = envelope.stream_envelope(robot, stream, params.envelope_margin)
    (path,) = (p for p in folder.iterdir() if p.name.startswith("envelope-"))
    with open(path, "wb") as f:
        np.save(f, -computed.v_max)
    envelope._CACHE.clear()
    again = envelope.stream_envelope(robot, stream, params.envelope_margin)
    assert again.v_max.tobytes() == computed.v_max.tobytes()


def test_the_time_optimal_bound_read_from_the_cache(robot, circle, params, folder, monkeypatch):
    from drfctl import topp

    stream = SimulatedStream(robot, circle, params, 0.85)
    computed = time_optimal(robot, stream.path, stream.q_start, stream.plan_digest)
    monkeypatch.setattr(topp, "joint_path", _no_ik)
    read = time_optimal(robot, stream.path, stream.q_start, stream.plan_digest)
    assert read == computed and len(read.per_move) == len(circle.moves)
    with pytest.raises(AssertionError, match="computed"):
        time_optimal(robot, stream.path, stream.q_start)  # no key: computed


def test_the_default_run_twice_gives_the_same_run(tmp_path):
    """The command as a user runs it: the first run keeps its plan check, the second reads
    it (no IK of the path); every figure but the solver's wall-clock time is the same."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "drfctl"
    env = dict(os.environ, DRFCTL_CACHE_DIR=str(tmp_path / "cache"), RERUN_ANALYTICS="0")
    outs = []
    for _ in range(2):
        done = subprocess.run(
            [str(exe), "run", "--json"], capture_output=True, text=True, env=env, timeout=300
        )
        assert done.returncode == 0, done.stderr
        outs.append(json.loads(done.stdout))
    assert [p.name.split("-")[0] for p in (tmp_path / "cache").iterdir()] == ["joint"]
    for out in outs:
        out.pop("qp_solve_us_median")
    assert outs[0] == outs[1]


def test_entries_and_clear_touch_only_the_caches_own_files(folder):
    cache.store("joint-path", "a", np.arange(4.0))
    cache.store("t-opt", "b", np.arange(2.0))
    other = folder / "notes.npy"
    other.write_bytes(b"the user's")
    (folder / ".t-opt-killed1.tmp").write_bytes(b"partial")
    found = cache.entries()
    assert sorted(e.kind for e in found) == ["joint-path", "t-opt"]
    assert {e.size for e in found} == {p.stat().st_size for p in folder.glob("*-*.npy")}
    assert cache.clear() == 2
    assert sorted(p.name for p in folder.iterdir()) == ["notes.npy"]
    assert cache.entries() == [] and cache.clear() == 0


def test_entries_of_no_folder(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "not made yet"))
    assert cache.entries() == [] and cache.clear() == 0
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    assert cache.entries() == [] and cache.clear() == 0


def test_the_cache_command_shows_and_clears(folder, capsys):
    import json

    from drfctl.cli import main

    cache.store("joint-path", "a", np.arange(4.0))
    cache.store("envelope", "b", np.arange(2.0))
    assert main(["cache", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["folder"] == str(folder) and shown["entries"] == 2
    assert shown["kinds"]["joint-path"]["entries"] == 1
    assert shown["bytes"] == sum(p.stat().st_size for p in folder.iterdir())
    assert main(["cache"]) == 0
    out = capsys.readouterr().out
    assert f"disk cache: {folder}: 2 entries" in out and "joint-path" in out
    assert main(["cache", "--clear"]) == 0
    out = capsys.readouterr().out
    assert f"removed 2 entries from {folder}" in out and ": 0 entries" in out
    assert list(folder.iterdir()) == []


def test_the_cache_command_when_off(monkeypatch, capsys):
    from drfctl.cli import main

    monkeypatch.setenv(cache.CACHE_ENV, "off")
    assert main(["cache"]) == 0
    assert capsys.readouterr().out.strip() == "disk cache: off (DRFCTL_CACHE_DIR=off)"
