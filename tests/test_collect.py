"""Collection: every family with every policy at tiny sizes, workers, and kill-and-resume."""

import hashlib
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from founder_gym.data.collect import ExpertSource, collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.policies import CorrelatedRandomPolicy, PolicyConfig
from founder_gym.data.recipes import Part, recipe
from founder_gym.data.storage import steps_by_source

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")
TINY = PolicyConfig(
    sac_learning_starts=400, sac_batch=32, sac_net=(32, 32), ppo_steps=64, checkpoint_every=100
)
FAMILIES = {
    "cheetah": "cheetah-run",
    "kitchen": "kitchen-microwave",
    "crafter": "crafter-hunt-cow",
    "reach": "reach-center",
}


def _actor_stages(folder, task, state_dim, action_dim):
    from founder_gym.experts.sac import Actor
    from founder_gym.experts.store import STAGES, save_actor

    for stage in STAGES:
        record = {"algorithm": "sac", "task": task, "state_dim": state_dim}
        record |= {"action_dim": action_dim, "hidden": [16], "log_std_bounds": [-5.0, 2.0]}
        record |= {"env_steps": 0, "fraction": 1.0}
        actor = Actor(state_dim, action_dim, (16,), (-5.0, 2.0))
        save_actor(actor, record, folder / f"{task}-{stage}.safetensors")
    return folder


@pytest.mark.parametrize("policy", ["random", "explore", "expert"])
@pytest.mark.parametrize("domain", sorted(FAMILIES))
def test_collect_every_family_and_policy(tmp_path, domain, policy):
    task = FAMILIES[domain]
    experts = ExpertSource()
    if policy == "expert" and domain == "cheetah":  # untrained stand-ins for the shipped actors
        experts = ExpertSource(str(_actor_stages(tmp_path / "experts", task, 17, 6)))
    report = collect(
        domain,
        [Part(policy, task, 1)],
        tmp_path / "ds",
        config=TINY,
        progress=False,
        experts=experts,
    )
    assert report.episodes_written == 1
    data = OfflineDataset(tmp_path / "ds")
    assert data.domain == domain and len(data) == 1
    assert {k: data.source(0)[k] for k in ("policy", "task")} == {"policy": policy, "task": task}
    images = data.images(0)
    assert images.dtype == np.uint8 and images.shape[1:] == (64, 64, 3) and images.std() > 0
    privileged = data.privileged(0)
    for other in (t for t in privileged if t.startswith("reward/")):
        assert privileged[other].shape == (data.lengths[0] + 1,)
    assert len([k for k in privileged if k.startswith("reward/")]) >= 3  # every task of the domain
    if policy == "explore":  # weights-only storage: safetensors plus a JSON record, no zip
        experts = tmp_path / "ds" / "experts"
        name = f"{task}-explore"
        assert sorted(p.name for p in experts.iterdir()) == [f"{name}.json", f"{name}.safetensors"]


def test_workers_split_random_collection(tmp_path):
    report = collect(
        "reach", [Part("random", "reach-center", 1000)], tmp_path / "ds", workers=2, progress=False
    )
    assert report.total_steps == 1000
    data = OfflineDataset(tmp_path / "ds")
    assert len(data) == 10
    # the two workers drew different episodes
    assert (
        len({hashlib.sha1(np.asarray(data.images(i)).tobytes()).hexdigest() for i in range(10)})
        == 10
    )


def test_correlated_random_actions():
    import gymnasium as gym

    policy = CorrelatedRandomPolicy(gym.spaces.Box(-1, 1, (2,), np.float32), 0.9, 0.5, seed=0)
    actions = np.stack([policy() for _ in range(2000)])
    lag = np.corrcoef(actions[:-1, 0], actions[1:, 0])[0, 1]
    assert lag > 0.8 and np.abs(actions).max() <= 1
    white = CorrelatedRandomPolicy(gym.spaces.Box(-1, 1, (2,), np.float32), 0.0, 0.5, seed=0)
    w = np.stack([white() for _ in range(2000)])
    assert abs(np.corrcoef(w[:-1, 0], w[1:, 0])[0, 1]) < 0.1


def _files_digest(root, episodes):
    return {
        i: hashlib.sha1((root / "data" / str(i) / "part-0.arrow").read_bytes()).hexdigest()
        for i in episodes
    }


def test_kill_and_resume_loses_nothing_written(tmp_path):
    out = tmp_path / "ds"
    command = [
        sys.executable,
        "-m",
        "founder_gym.cli.main",
        "collect",
        "reach",
        "--steps",
        "40000",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    # An episode's folder appears before the metadata commits it: wait for one more
    # folder than the number of committed episodes the test needs.
    while time.time() < deadline and len(list((out / "data").glob("[0-9]*"))) < 31:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed = OfflineDataset(out)  # readable right after the kill
    assert 30 <= len(killed) < 400
    killed.validate()
    digest = _files_digest(out, range(len(killed)))
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    resumed = OfflineDataset(out)
    assert resumed.total_steps == 40000 and len(resumed) == 400
    assert _files_digest(out, range(len(killed))) == digest  # nothing written was lost or changed
    assert steps_by_source(out) == {("random", "reach-top-left"): 40000}


_ORPHAN_SCRIPT = """
import multiprocessing as mp, os, signal, sys


def work(channel, ready, parent):
    from founder_gym.data.collect import _send

    ready.set()
    _send(channel, ("done", 0), parent)  # blocks: the queue is full


if __name__ == "__main__":
    context = mp.get_context("spawn")
    channel, ready = context.Queue(maxsize=1), context.Event()
    channel.put(("episode", None))
    worker = context.Process(target=work, args=(channel, ready, os.getpid()))
    worker.start()
    ready.wait(timeout=60)
    print(worker.pid, flush=True)
    sys.stdin.readline()
    os.kill(os.getpid(), signal.SIGKILL)  # the collector dies without draining the queue
"""


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as status:
            return any(line.split()[1:2] == ["Z"] for line in status if line.startswith("State"))
    except FileNotFoundError:
        return True


def test_worker_blocked_on_a_full_queue_exits_when_the_collector_dies(tmp_path):
    script = tmp_path / "collector.py"
    script.write_text(_ORPHAN_SCRIPT)
    collector = subprocess.Popen(
        [sys.executable, str(script)], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    worker = int(collector.stdout.readline())
    time.sleep(1.0)  # the worker is blocked in its put by now
    assert not _gone(worker)
    collector.stdin.write(b"\n")
    collector.stdin.flush()
    collector.wait(timeout=30)
    deadline = time.time() + 30
    while time.time() < deadline and not _gone(worker):
        time.sleep(0.1)
    alive = not _gone(worker)
    if alive:
        os.kill(worker, signal.SIGKILL)
    assert not alive, "the orphaned worker still waits on the dead collector's queue"


def test_recipes():
    parts = recipe("cpu-small-cheetah", "cheetah")
    assert sum(p.steps for p in parts) == pytest.approx(100_000, abs=10)
    assert {p.policy for p in parts} == {"random", "explore", "expert"}
    assert sum(p.steps for p in parts if p.policy == "expert") == pytest.approx(
        2 / 3 * 100_000, rel=0.01
    )
    assert sum(p.steps for p in recipe("paper-walker", "walker")) == 2_500_000
    with pytest.raises(ValueError, match="for domain 'walker', not 'cheetah'"):
        recipe("cpu-small-walker", "cheetah")
    with pytest.raises(ValueError, match="unknown recipe"):
        recipe("huge-cheetah", "cheetah")


def test_bad_collect_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown policy"):
        collect("reach", [Part("greedy", "reach-center", 10)], tmp_path / "a", progress=False)
    with pytest.raises(ValueError, match="belongs to domain 'cheetah'"):
        collect("reach", [Part("random", "cheetah-run", 10)], tmp_path / "b", progress=False)
    collect("reach", [Part("random", "reach-center", 10)], tmp_path / "c", progress=False)
    from founder_gym.data.storage import DatasetError

    with pytest.raises(DatasetError, match="domain 'reach', not 'cheetah'"):
        collect("cheetah", [Part("random", "cheetah-run", 10)], tmp_path / "c", progress=False)
