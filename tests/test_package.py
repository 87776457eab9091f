"""The package imports fast and lazily, and its CLI lists the tasks."""

import json
import subprocess
import sys

import gymnasium as gym
import pytest

import founder_gym
from founder_gym.cli.main import main


def test_import_is_fast_and_lazy():
    code = (
        "import sys, time, json; t = time.perf_counter(); import founder_gym; "
        "print(json.dumps({'seconds': time.perf_counter() - t, "
        "'heavy': [m for m in ('torch', 'mujoco', 'dm_control', 'stable_baselines3') "
        "if m in sys.modules]}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["heavy"] == []
    assert report["seconds"] < 2.0


def test_every_task_is_registered():
    ids = founder_gym.registered_ids()
    assert (
        len(ids) == len(founder_gym.TASKS) == 14 + 5 + 5 + 6 + 5
    )  # dmc, reach, kitchen, crafter, minedojo
    for env_id in ids:
        assert env_id in gym.registry
    assert "founder/stickman-flip-v0" in ids
    assert founder_gym.registered_ids("quadruped") == [
        "founder/quadruped-stand-v0",
        "founder/quadruped-walk-v0",
        "founder/quadruped-run-v0",
    ]


def test_module_prefix_make_works():
    env = gym.make("founder_gym:founder/reach-center-v0")
    obs, _ = env.reset(seed=0)
    assert obs["prompt"] == "move to the center of the arena"
    env.close()


def test_unknown_id_errors():
    with pytest.raises(gym.error.Error, match="cheetah-moonwalk"):
        gym.make("founder/cheetah-moonwalk-v0")
    with pytest.raises(KeyError, match=r"unknown task 'cheetah-moonwalk'.*cheetah-run"):
        founder_gym.get_task("cheetah-moonwalk")
    with pytest.raises(KeyError, match="unknown domain 'dog'"):
        founder_gym.tasks_of_domain("dog")


def test_cli_tasks_prints_the_table(capsys):
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    assert "founder/cheetah-stand-v0" in out
    assert "standing on the floor like a human" in out
    assert "930" in out
