import json

from drfctl.cli import main
from drfctl.profiles import profiles_dir


def test_profiles_json_lists_robots_and_tasks(capsys):
    assert main(["profiles", "--json"]) == 0
    cat = json.loads(capsys.readouterr().out)
    (robot,) = cat["robots"]
    assert {k: robot[k] for k in ("name", "dof")} == {"name": "er3a-c60", "dof": 6}
    assert robot["urdf"].endswith("er3a-c60.urdf") and robot["path"].endswith("er3a-c60.toml")
    assert {t["name"]: t["robot"] for t in cat["tasks"]} == {
        "circle": "er3a-c60",
        "pentagon": "er3a-c60",
    }
    assert [c["name"] for c in cat["scaling"]] == ["paper"]


def test_profiles_show_resolves_robots_tasks_scaling(capsys):
    assert main(["profiles", "show", "er3a-c60", "--json"]) == 0
    robot = json.loads(capsys.readouterr().out)
    assert robot["kind"] == "robot" and robot["qddot_max"] == [20, 20, 22, 28, 28, 36]
    path = profiles_dir() / "tasks" / "pentagon.toml"
    assert main(["profiles", "show", str(path), "--json"]) == 0
    task = json.loads(capsys.readouterr().out)
    assert task["kind"] == "task" and len(task["moves"]) == 5 and task["plane"] == "yz"
    assert main(["profiles", "show", "paper", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["Ff"] == 125


def test_profiles_show_unknown_is_one_line(capsys):
    assert main(["profiles", "show", "hexapod"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown profile 'hexapod'" in err and "er3a-c60" in err
