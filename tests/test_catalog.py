import json

import pytest

from drfctl.cli import main
from drfctl.profiles import profiles_dir


def test_profiles_json_lists_robots_and_tasks(capsys):
    assert main(["profiles", "--json"]) == 0
    cat = json.loads(capsys.readouterr().out)
    er3a, panda = cat["robots"]
    assert {k: er3a[k] for k in ("name", "dof")} == {"name": "er3a-c60", "dof": 6}
    assert er3a["urdf"].endswith("er3a-c60.urdf") and er3a["path"].endswith("er3a-c60.toml")
    # the second robot's URDF comes from the example-robot-data wheel, not from profiles/
    assert {k: panda[k] for k in ("name", "dof")} == {"name": "panda", "dof": 7}
    assert panda["urdf"].endswith("panda_description/urdf/panda.urdf")
    assert "site-packages" in panda["urdf"] or "dist-packages" in panda["urdf"]
    assert {t["name"]: t["robot"] for t in cat["tasks"]} == {
        "circle": "er3a-c60",
        "panda-circle": "panda",
        "pentagon": "er3a-c60",
    }
    assert [c["name"] for c in cat["scaling"]] == ["paper"]
    assert [o["name"] for o in cat["overrides"]] == ["step-0.3", "stop-and-go"]


def test_a_robot_whose_package_is_missing_is_listed_unavailable(tmp_path, monkeypatch):
    from drfctl import catalog as cat_mod

    (tmp_path / "tasks").mkdir()
    (tmp_path / "scaling").mkdir()
    text = (profiles_dir() / "panda.toml").read_text()
    (tmp_path / "arm.toml").write_text(text.replace("example-robot-data", "no-such-dist"))
    monkeypatch.setattr(
        cat_mod, "bundled", lambda kind: {"robot": {"arm": tmp_path / "arm.toml"}}.get(kind, {})
    )
    (robot,) = cat_mod.catalog()["robots"]
    assert robot["dof"] is None and "'no-such-dist' is not installed" in robot["error"]


def test_profiles_show_resolves_robots_tasks_scaling(capsys):
    assert main(["profiles", "show", "er3a-c60", "--json"]) == 0
    robot = json.loads(capsys.readouterr().out)
    assert robot["kind"] == "robot" and robot["limits"]["qddot_max"] == [20, 20, 22, 28, 28, 36]
    path = profiles_dir() / "tasks" / "pentagon.toml"
    assert main(["profiles", "show", str(path), "--json"]) == 0
    task = json.loads(capsys.readouterr().out)
    assert task["kind"] == "task" and len(task["moves"]) == 5 and task["plane"] == "yz"
    assert main(["profiles", "show", "paper", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["Ff"] == 125
    assert main(["profiles", "show", "panda", "--json"]) == 0
    panda = json.loads(capsys.readouterr().out)
    # position and velocity limits from the URDF (the profile gives none), jerk from it
    limits = panda["limits"]
    assert limits["q_max"][3] == -0.0698 and limits["qdot_max"][6] == 2.61
    assert limits["qdddot_max"][0] == 7500 and len(panda["joints"]) == 7
    assert main(["profiles", "show", "step-0.3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["points"] == [[0.5, 0.3], [1.5, 1.0]]


def test_profiles_show_unknown_is_one_line(capsys):
    assert main(["profiles", "show", "hexapod"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown profile 'hexapod'" in err and "er3a-c60" in err


def test_show_looks_in_every_kind_and_names_them_all(tmp_path, monkeypatch):
    from drfctl.catalog import show
    from drfctl.errors import UnknownProfileError
    from drfctl.profiles import KINDS, bundled

    monkeypatch.chdir(tmp_path)
    (tmp_path / "stop-and-go").mkdir()  # a folder does not hide the bundled profile
    ov = show("stop-and-go")
    assert ov["kind"] == "override" and ov["points"] == [[0.4, 0.0], [0.9, 1.0]]
    with pytest.raises(UnknownProfileError) as info:
        show("hexapod")
    assert info.value.kind is None
    assert info.value.available == [n for kind in KINDS for n in bundled(kind)]
    assert len(info.value.available) == sum(len(bundled(kind)) for kind in KINDS) >= 8
