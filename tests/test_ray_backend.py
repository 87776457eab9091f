"""Collection parts and evaluation episodes on a local Ray instance with 2 workers, against
the local path."""

from __future__ import annotations

import hashlib
import os

import numpy as np
import pytest

from founder_gym.agents.random_agent import RandomPolicy
from founder_gym.common.ray_cluster import LOCAL_SYSTEM_CONFIG, check_backend
from founder_gym.data.collect import collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.recipes import Part
from founder_gym.data.storage import steps_by_source
from founder_gym.eval.evaluate import evaluate
from founder_gym.eval.ray_evaluate import chunks, evaluate_on_ray, merge

ray = pytest.importorskip("ray", reason="the ray backend is the optional [distributed] extra")
PARTS = [Part("random", "reach-center", 300), Part("random", "reach-top-left", 200)]


@pytest.fixture(scope="module")
def cluster():
    """One local Ray instance of 2 CPUs for the module (each call joins it)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        _system_config=LOCAL_SYSTEM_CONFIG,
    )
    yield
    ray.shutdown()


def _episodes(root) -> list[tuple[str, str, int]]:
    data = OfflineDataset(root)
    return [
        (
            data.source(i)["task"],
            hashlib.sha1(
                np.asarray(data.images(i)).tobytes() + data.actions(i).tobytes()
            ).hexdigest(),
            int(data.lengths[i]),
        )
        for i in range(len(data))
    ]


def test_ray_collection_writes_the_local_datasets_episodes(cluster, tmp_path):
    local = collect("reach", PARTS, tmp_path / "local", workers=2, progress=False)
    on_ray = collect("reach", PARTS, tmp_path / "ray", workers=2, progress=False, backend="ray")
    assert on_ray.total_steps == local.total_steps >= 500  # whole episodes of each job
    assert steps_by_source(tmp_path / "ray") == steps_by_source(tmp_path / "local")
    # the same episodes; the ray backend writes them in job order, so its files repeat
    assert sorted(_episodes(tmp_path / "ray")) == sorted(_episodes(tmp_path / "local"))
    again = collect("reach", PARTS, tmp_path / "ray2", workers=2, progress=False, backend="ray")
    assert again.episodes_written == on_ray.episodes_written
    assert _episodes(tmp_path / "ray2") == _episodes(tmp_path / "ray")
    # a rerun has nothing left to collect
    done = collect("reach", PARTS, tmp_path / "ray", workers=2, progress=False, backend="ray")
    assert done.steps_written == 0


def test_ray_evaluation_runs_the_local_episodes(cluster, tmp_path):
    agent = RandomPolicy.save_seed(tmp_path / "random-agent", 3)
    result = evaluate_on_ray(str(agent), "reach-center", n_episodes=5, seed=10, workers=2)
    assert chunks(5, 2) == [(0, 2), (2, 5)]
    expected = merge(
        [
            evaluate(
                RandomPolicy.load(agent, "reach-center"),
                "reach-center",
                n_episodes=b - a,
                seed=10 + a,
            )
            for a, b in chunks(5, 2)
        ]
    )
    assert result["returns"] == pytest.approx(expected["returns"])
    assert result["normalized"] == pytest.approx(expected["normalized"])
    assert np.asarray(result["rewards"]).shape == np.asarray(expected["rewards"]).shape
    assert result["mean_return"] == pytest.approx(np.mean(expected["returns"]))
    assert len(result["final_state"]) == 5 and result["env_id"] == "founder/reach-center-v0"
    with pytest.raises(ValueError, match="3 prompts"):
        evaluate_on_ray(str(agent), "reach-center", prompt=["a", "b", "c"], n_episodes=2)


def test_merge_pads_chunks_of_other_lengths():
    a = {"env_id": "e", "returns": [1.0], "normalized": [0.1], "success": [None]}
    a |= {"final_state": [[0.0]], "prompt": [None], "rewards": [[1.0]], "trace": None}
    b = {"env_id": "e", "returns": [2.0, 3.0], "normalized": [0.2, 0.3], "success": [None, None]}
    b |= {"final_state": [[1.0], [2.0]], "prompt": [None, None], "trace": None}
    b["rewards"] = [[1.0, 1.0], [1.0, 2.0]]
    merged = merge([a, b])
    assert merged["rewards"] == [[1.0, 1.0, 1.0], [0.0, 1.0, 2.0]]
    assert merged["mean_return"] == 2.0 and merged["success_rate"] is None


def test_bad_backend():
    with pytest.raises(ValueError, match="'spark'"):
        check_backend("spark")
