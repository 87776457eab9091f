"""Dataset storage: Minari round trip, crash leftovers, bad input, GenRL import, sampling."""

import json
import uuid

import gymnasium as gym
import minari
import numpy as np
import pytest

from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.episode import Episode
from founder_gym.data.genrl_import import import_genrl
from founder_gym.data.sampler import SequenceSampler
from founder_gym.data.storage import DatasetError, DatasetWriter

BOX = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


def make_episode(n, seed=0, terminated=False, size=16):
    rng = np.random.default_rng(seed)
    return Episode(
        images=rng.integers(0, 256, (n + 1, size, size, 3), dtype=np.uint8),
        actions=rng.uniform(-1, 1, (n, 2)).astype(np.float32),
        terminated=terminated,
        states=rng.normal(size=(n + 1, 3)).astype(np.float32),
        task_rewards={"reach-center": rng.normal(size=n + 1).astype(np.float32)},
        task_success={"reach-center": rng.random(n + 1) > 0.5},
        source={"policy": "random", "task": "reach-center"},
        seed=seed,
    )


@pytest.fixture
def dataset_dir(tmp_path):
    root = tmp_path / "toy-v0"
    writer = DatasetWriter.open(root, "reach", 16, BOX)
    episodes = [make_episode(n, seed=n, terminated=(n == 7)) for n in (5, 7, 12)]
    for episode in episodes:
        writer.write(episode)
    return root, episodes


def test_minari_opens_the_dataset(dataset_dir, monkeypatch):
    root, episodes = dataset_dir
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root.parent))
    data = minari.load_dataset("toy-v0")
    assert data.total_episodes == 3 and data.total_steps == 24
    for loaded, written in zip(data.iterate_episodes(), episodes, strict=True):
        np.testing.assert_array_equal(loaded.observations["image"], written.images)  # lossless
        np.testing.assert_allclose(loaded.actions, written.actions)
        assert loaded.terminations[-1] == written.terminated
        np.testing.assert_allclose(loaded.infos["privileged/state"], written.states)
        np.testing.assert_array_equal(loaded.infos["is_first"], np.arange(written.length + 1) == 0)


def test_training_steps_convention(dataset_dir):
    root, episodes = dataset_dir
    data = OfflineDataset(root)
    steps = data.steps(1)
    assert steps["image"].shape == (8, 16, 16, 3)
    np.testing.assert_array_equal(steps["action"][0], 0.0)  # nothing led to o_0
    np.testing.assert_allclose(steps["action"][1:], episodes[1].actions)  # a_{t-1}
    assert steps["is_first"].tolist() == [True] + [False] * 7
    assert (
        steps["is_last"][-1] and steps["is_terminal"][-1] and not data.steps(0)["is_terminal"].any()
    )
    priv = data.privileged(2)
    np.testing.assert_allclose(
        priv["reward/reach-center"], episodes[2].task_rewards["reach-center"]
    )
    np.testing.assert_array_equal(
        priv["success/reach-center"], episodes[2].task_success["reach-center"]
    )


def test_sampler_windows_stay_inside_episodes_and_repeat(dataset_dir):
    root, _ = dataset_dir
    data = OfflineDataset(root)
    sampler = SequenceSampler(data, batch_size=64, seq_len=6, seed=3)
    assert sampler.num_windows == (5 + 2 - 6) + (7 + 2 - 6) + (12 + 2 - 6)
    seen = set()
    for _ in range(5):
        batch = sampler.sample()
        assert (
            batch["image"].shape == (64, 6, 16, 16, 3)
            and batch["image"].dtype.is_floating_point is False
        )
        for b in range(64):
            e, s = int(batch["episode"][b]), int(batch["start"][b])
            seen.add((e, s))
            assert s >= 0 and s + 6 <= data.lengths[e] + 1  # never crosses the episode's end
            np.testing.assert_array_equal(batch["image"][b].numpy(), data.images(e)[s : s + 6])
            assert bool(batch["is_first"][b, 0]) == (s == 0) and not batch["is_first"][b, 1:].any()
    assert len(seen) == sampler.num_windows  # uniform over all windows: all seen
    again = SequenceSampler(data, 64, 6, seed=3).sample()
    prefetched = SequenceSampler(data, 64, 6, seed=3, prefetch=2)
    first = prefetched.sample()
    prefetched.close()
    assert (again["start"] == first["start"]).all() and (again["episode"] == first["episode"]).all()
    with pytest.raises(ValueError, match="no episode"):
        SequenceSampler(data, 4, 20)


def test_reopen_rejects_mismatch_and_changes_nothing(dataset_dir):
    root, _ = dataset_dir
    before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    with pytest.raises(DatasetError, match="domain 'reach', not 'cheetah'"):
        DatasetWriter.open(root, "cheetah", 16, BOX)
    with pytest.raises(DatasetError, match="image size 16, not 64"):
        DatasetWriter.open(root, "reach", 64, BOX)
    with pytest.raises(DatasetError, match="action space"):
        DatasetWriter.open(root, "reach", 16, gym.spaces.Box(-1.0, 1.0, (3,), np.float32))
    writer = DatasetWriter.open(root, "reach", 16, BOX)
    with pytest.raises(DatasetError, match="actions of shape"):
        writer.write(
            make_episode(3).__class__(
                **{**make_episode(3).__dict__, "actions": np.zeros((3, 5), np.float32)}
            )
        )
    with pytest.raises(DatasetError, match="images of shape"):
        writer.write(make_episode(3, size=8))
    after = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert before == after
    data = OfflineDataset(root)
    with pytest.raises(DatasetError, match="domain 'reach', the agent's is 'walker'"):
        data.check_compatible("walker")
    with pytest.raises(DatasetError, match="action dimension 2, the agent expects 6"):
        data.check_compatible("reach", action_dim=6)


def test_corrupt_files_are_named(dataset_dir):
    root, _ = dataset_dir
    episode_file = root / "data" / "1" / "part-0.arrow"
    episode_file.write_bytes(episode_file.read_bytes()[:1000])  # truncated
    data = OfflineDataset(root)
    with pytest.raises(DatasetError, match=r"data/1/part-0.arrow: unreadable"):
        data.images(1)
    data.images(0)  # the others still read
    (root / "data" / "metadata.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"metadata\.json: corrupt JSON"):
        OfflineDataset(root)


def test_recover_drops_unfinished_leftovers(dataset_dir):
    root, _ = dataset_dir
    data_dir = root / "data"
    (data_dir / ".3.partial").mkdir()
    (data_dir / ".3.partial" / "part-0.arrow").write_bytes(b"half an episode")
    meta = json.loads((data_dir / "metadata.json").read_text())
    meta["total_episodes"] = 2  # killed after the rename of episode 2, before the metadata
    (data_dir / "metadata.json").write_text(json.dumps(meta))
    writer = DatasetWriter.open(root, "reach", 16, BOX)
    assert writer.metadata["total_episodes"] == 3 and writer.metadata["total_steps"] == 24
    assert not (data_dir / ".3.partial").exists()
    assert writer.write(make_episode(4)) == 3


def _genrl_fixture(directory, episodes, size=16, action_dim=2):
    directory.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for idx, length in enumerate(episodes):
        first = np.zeros(length, bool)
        first[0] = True
        last = np.zeros(length, bool)
        last[-1] = True
        action = rng.uniform(-1, 1, (length, action_dim)).astype(np.float32)
        action[0] = 0
        np.savez(
            directory / f"{idx}-20240101T000000-{uuid.uuid4().hex}-{length}.npz",
            observation=rng.integers(0, 256, (length, 3, size, size), dtype=np.uint8),
            action=action,
            is_first=first,
            is_last=last,
            is_terminal=np.zeros(length, bool),
            reward=np.zeros(length, np.float32),
        )


def test_genrl_importer(tmp_path):
    source = tmp_path / "genrl"
    _genrl_fixture(source, [10, 6])
    steps = import_genrl(source, tmp_path / "imported", "walker-run", progress=False)
    assert steps == 9 + 5
    data = OfflineDataset(tmp_path / "imported")
    assert data.domain == "walker" and len(data) == 2
    original = np.load(next(source.glob("0-*.npz")))
    np.testing.assert_array_equal(data.images(0), original["observation"].transpose(0, 2, 3, 1))
    np.testing.assert_allclose(data.steps(0)["action"], original["action"])  # same convention
    bad = tmp_path / "bad"
    _genrl_fixture(bad, [5])
    next(bad.glob("*.npz")).write_bytes(b"garbage")
    with pytest.raises(DatasetError, match="unreadable npz"):
        import_genrl(bad, tmp_path / "never", "walker-run", progress=False)
    assert not (tmp_path / "never").exists()
