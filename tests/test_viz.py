"""Rerun recordings written by drfctl view, read back."""

import os
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest

rerun = pytest.importorskip("rerun")
from conftest import rerun_cli  # noqa: E402

from drfctl.cli import main  # noqa: E402


def entities(rrd: Path) -> dict[str, int]:
    """Temporal rows per entity path."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = defaultdict(int)
    for chunk in RrdReader(rrd).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    return rows


def static_entities(rrd: Path) -> set[str]:
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(rrd).stream() if c.is_static}


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    for method in ("drf", "fb"):
        assert (
            main(
                [
                    "run",
                    "--task",
                    "pentagon",
                    "--method",
                    method,
                    "--t-end",
                    "1.6",
                    "--out",
                    str(d / f"{method}.mcap"),
                    "--json",
                ]
            )
            == 0
        )
    rrd = d / "cmp.rrd"
    assert main(["view", str(d / "drf.mcap"), str(d / "fb.mcap"), "--save", str(rrd)]) == 0
    return d, rrd


def test_recording_verifies(two_runs):
    _, rrd = two_runs
    env = {"RERUN_ANALYTICS": "0", "PATH": os.environ.get("PATH", ""), "HOME": str(rrd.parent)}
    out = subprocess.run(
        [rerun_cli(), "rrd", "verify", str(rrd)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_two_runs_are_kept_apart_with_every_cycle(two_runs):
    from drfctl.mcapio.cycles import CYCLE_TOPIC
    from drfctl.mcapio.framing import read_mcap

    d, rrd = two_runs
    rows = entities(rrd)
    for method in ("drf", "fb"):
        cycles = len(read_mcap(d / f"{method}.mcap").messages[CYCLE_TOPIC])
        assert rows[f"/world/runs/{method}/robot"] == cycles
        assert rows[f"/world/runs/{method}/tool"] == cycles
        assert rows[f"/speed/{method}/ratio"] == cycles
        assert rows[f"/errors/translation/{method}"] == cycles
        assert rows[f"/joints/joint_3/qddot/{method}"] == cycles
    assert rows["/world/runs/drf/robot"] != rows["/world/runs/fb/robot"]


def test_limits_nominal_and_paths_are_there(two_runs):
    _, rrd = two_runs
    rows = entities(rrd)
    for j in range(1, 7):
        for key in ("q", "qdot", "qddot"):
            assert rows[f"/joints/joint_{j}/{key}/limit_max"] == 2
            assert rows[f"/joints/joint_{j}/{key}/limit_min"] == 2
            # the plan check's trajectory: 400 samples inside each of the pentagon's 5 moves
            assert rows[f"/joints/joint_{j}/{key}/nominal"] == 5 * 400
    static = static_entities(rrd)
    assert {
        "/world/nominal_path",
        "/plane/nominal",
        "/plane/runs/drf/performed",
        "/plane/runs/fb/performed",
    } <= static


def test_limit_line_values_are_the_profile_limits(two_runs):
    import numpy as np
    from rerun.chunk import RrdReader

    _, rrd = two_runs
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == "/joints/joint_2/qddot/limit_max" and not chunk.is_static:
            batch = chunk.to_record_batch()
            col = batch.column(batch.schema.names.index("Scalars:scalars"))
            values = np.concatenate([np.asarray(v) for v in col.to_pylist()])
            np.testing.assert_array_equal(values, [20.0, 20.0])  # eq. (8)
            return
    raise AssertionError("limit line not found")


def test_blueprint_is_saved(two_runs):
    from rerun.chunk import RrdReader

    _, rrd = two_runs
    assert len(RrdReader(rrd).blueprints()) == 1


def test_view_of_a_stream_recording(tmp_path):
    rec = Path(__file__).parent.parent / "recordings" / "circle_0.85.mcap"
    rrd = tmp_path / "stream.rrd"
    assert main(["view", str(rec), "--save", str(rrd)]) == 0
    rows = entities(rrd)
    assert rows["/joints/joint_3/qdot/nominal"] == 426
    assert rows["/joints/joint_3/qdot/limit_max"] == 2
    assert "/world/nominal_path" in static_entities(rrd)
    assert not any(path.startswith("/world/runs") for path in rows)


def test_run_rerun_option(tmp_path, capsys):
    rrd = tmp_path / "r.rrd"
    assert main(["run", "--task", "pentagon", "--t-end", "2.2", "--rerun", str(rrd)]) == 0
    assert rrd.is_file() and f"rerun: {rrd}" in capsys.readouterr().out
    assert entities(rrd)["/speed/drf/ratio"] > 1000
    assert main(["run", "--task", "pentagon", "--t-end", "2.2", "--rerun", str(rrd)]) == 2
    assert "exists; use --force" in capsys.readouterr().err


def scalars(rrd: Path, entity: str):
    import numpy as np
    from rerun.chunk import RrdReader

    out = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            col = batch.column(batch.schema.names.index("Scalars:scalars"))
            out += [np.asarray(v, dtype=float) for v in col.to_pylist()]
    return np.concatenate(out) if out else np.zeros(0)


def test_speed_override_and_jerk_of_the_panda_are_shown(tmp_path):
    import numpy as np

    log, rrd = tmp_path / "p.mcap", tmp_path / "p.rrd"
    argv = ["run", "--task", "panda-circle", "--override", "step-0.3", "--out", str(log)]
    assert main([*argv, "--json"]) == 0
    assert main(["view", str(log), "--save", str(rrd)]) == 0
    rows = entities(rrd)
    # the override is drawn in the speed-ratio plot where it caps, on every cycle
    ov = scalars(rrd, "/speed/drf/override")
    ratio = scalars(rrd, "/speed/drf/ratio")
    assert len(ov) == len(ratio) == rows["/speed/drf/ratio"] > 1000
    capped = ~np.isnan(ov)
    assert capped.sum() == 500 and set(ov[capped]) == {0.3}  # 1 s at 2 ms
    assert np.all(ratio[capped] <= 0.3 + 1e-12)
    # a robot with jerk limits gets a jerk plot per joint, with its limit lines
    assert rows["/joints/panda_joint2/qdddot/drf"] == rows["/speed/drf/ratio"]
    np.testing.assert_array_equal(
        scalars(rrd, "/joints/panda_joint2/qdddot/limit_max"), [3750.0, 3750.0]
    )
    # the robot from its URDF: every visual of the Panda as a mesh, its joints every cycle
    model = "/world/runs/drf/urdf"
    meshes = columns_at(rrd, f"{model}/panda/visual_geometries/", "Asset3D:blob")
    assert len(meshes) == 11
    cycles = rows["/speed/drf/ratio"]
    for j in range(1, 8):
        assert rows[f"{model}/joint_transforms/panda_joint{j}"] == cycles
    # the tool frame's axes: the columns of the tool rotation, 5 cm long, at every cycle
    assert rows["/world/runs/drf/tool_axes"] == cycles
    from drfctl.mcapio.runlog import open_run_log

    run = open_run_log(log)
    vectors = column_values(rrd, "/world/runs/drf/tool_axes", "Arrows3D:vectors")
    k = 321
    np.testing.assert_allclose(
        np.array(vectors[k]), 0.05 * run.record.tool.rotations[k].T, atol=1e-6
    )


def columns_at(rrd: Path, prefix: str, column: str) -> set[str]:
    """Entities under ``prefix`` that have ``column`` (static or not)."""
    from rerun.chunk import RrdReader

    return {
        c.entity_path
        for c in RrdReader(rrd).stream()
        if c.entity_path.startswith(prefix) and column in c.to_record_batch().schema.names
    }


def column_values(rrd: Path, entity: str, column: str) -> list:
    """The rows of ``column`` of ``entity``'s temporal chunks, in order."""
    from rerun.chunk import RrdReader

    out = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            out += batch.column(batch.schema.names.index(column)).to_pylist()
    return out


def test_a_urdf_naming_files_outside_installed_packages_gets_no_model(robot):
    from types import SimpleNamespace

    from drfctl.viz.urdf import mesh_packages

    def urdf(ref: str) -> SimpleNamespace:
        text = f'<robot name="r"><link name="a"><visual><geometry><mesh filename="{ref}"/>'
        return SimpleNamespace(
            urdf_bytes=(text + "</geometry></visual></link></robot>").encode(), urdf_path=None
        )

    assert mesh_packages(robot) == []  # the ER3A-C60's URDF has no meshes
    ok = "package://example-robot-data/robots/panda_description/meshes/visual/link1.dae"
    assert len(mesh_packages(urdf(ok))) == 1
    for bad in (
        "/etc/passwd",
        "file:///etc/passwd",
        "package://example-robot-data/../../../etc/passwd",
        "package://not-installed/m.stl",
        "package://example-robot-data/robots/no_such.stl",
    ):
        assert mesh_packages(urdf(bad)) is None, bad


def test_a_recorded_override_is_drawn_as_a_step(tmp_path):
    import numpy as np

    rec, rrd = tmp_path / "rec.mcap", tmp_path / "rec.rrd"
    assert main(["record", "--override", "step-0.3", "-o", str(rec)]) == 0
    assert main(["view", str(rec), "--save", str(rrd)]) == 0
    values = scalars(rrd, "/speed/rec/override")
    np.testing.assert_array_equal(values, [1.0, 1.0, 0.3, 0.3, 1.0, 1.0])


def test_the_envelope_cap_is_logged_and_drawn_on_the_speed_plot(tmp_path):
    import numpy as np

    from drfctl.mcapio.runlog import open_run_log

    log, rrd = tmp_path / "e.mcap", tmp_path / "e.rrd"
    assert main(["run", "--method", "envelope", "--out", str(log)]) == 0
    assert main(["view", str(log), "--save", str(rrd)]) == 0
    logged = open_run_log(log).record.trace
    cap = scalars(rrd, "/speed/envelope/envelope")
    ratio = scalars(rrd, "/speed/envelope/ratio")
    assert len(cap) == len(ratio) == logged.cycles
    np.testing.assert_allclose(cap, logged.envelope_cap)
    assert np.all(np.isfinite(cap)) and np.all(ratio <= cap + 1e-9)
    # a method without the envelope draws no cap
    fb_log, fb_rrd = tmp_path / "f.mcap", tmp_path / "f.rrd"
    assert main(["run", "--method", "fb", "--out", str(fb_log)]) == 0
    assert main(["view", str(fb_log), "--save", str(fb_rrd)]) == 0
    assert "/speed/fb/envelope" not in entities(fb_rrd)
