"""The mini VLM's held-out split: every n-th episode of each recipe part, recorded in the
weights, and the legacy split for weights that record none."""

import numpy as np
import pytest

from founder_gym.data.collect import collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.policies import PolicyConfig
from founder_gym.data.recipes import Part
from founder_gym.vlm.holdout import Holdout


@pytest.fixture(scope="module")
def parts_dataset(tmp_path_factory):
    """A reach dataset of a long random part, then two short expert parts (acting at random:
    only the split is tested)."""
    root = tmp_path_factory.mktemp("holdout") / "reach-v0"
    parts = [
        Part("random", "reach-center", 1200),
        Part("expert", "reach-top-left", 400),
        Part("expert", "reach-bottom-right", 400),
    ]
    collect("reach", parts, root, config=PolicyConfig(sac_learning_starts=10_000), progress=False)
    return OfflineDataset(root)


def _parts(data: OfflineDataset) -> list[tuple[str, str]]:
    return [(data.source(i)["policy"], data.source(i)["task"]) for i in range(len(data))]


def test_every_part_has_held_out_episodes_in_proportion(parts_dataset):
    parts = _parts(parts_dataset)
    every = 3
    held = Holdout(every=every).mask(parts_dataset)
    assert held.shape == (len(parts_dataset),) and held.dtype == bool
    for part in set(parts):
        ids = [i for i, p in enumerate(parts) if p == part]
        assert len(ids) >= every, part  # each part is long enough to hold one out
        # the every-th, 2 every-th, ... episode of the part, in recording order
        assert [i for i in ids if held[i]] == ids[every - 1 :: every], part
    legacy = Holdout(every=every, rule="every").mask(parts_dataset)
    assert list(np.flatnonzero(legacy)) == list(range(every - 1, len(parts_dataset), every))


def test_the_split_is_recorded_in_the_weights_and_read_back(tmp_path):
    assert Holdout.of_weights({}) == Holdout(every=10, rule="every")  # weights before it
    assert Holdout.of_weights(None) == Holdout(every=10, rule="every")
    split = Holdout(every=7)
    assert Holdout.of_weights(split.to_metadata()) == split
    with pytest.raises(ValueError, match="is not a held-out split"):
        Holdout.of_weights({"holdout": "{not json"})
    with pytest.raises(ValueError, match=r"Holdout\.rule must be one of"):
        Holdout.of_weights({"holdout": '{"every": 10, "rule": "random"}'})
    with pytest.raises(ValueError, match=r"Holdout\.every must be an int >= 2"):
        Holdout(every=1)
    from founder_gym.vlm.train_mini import MiniTrainConfig

    with pytest.raises(ValueError, match=r"Holdout\.rule must be one of"):
        MiniTrainConfig(holdout_rule="odd")
    assert MiniTrainConfig().holdout == Holdout(every=10, rule="per-source")
