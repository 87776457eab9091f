"""The task tour writes its rollout grid and returns table."""

import json

import imageio.v2 as imageio
import numpy as np

from founder_gym.common.media import video_grid
from founder_gym.eval.tour import TourConfig, run_tour


def test_tour_on_two_tasks(tmp_path):
    out = run_tour(
        TourConfig(
            out_dir=tmp_path,
            env_ids=("founder/reach-center-v0", "founder/cheetah-run-v0"),
            gif_frames=4,
        )
    )
    results = json.loads((out / "random_returns.json").read_text())
    assert [r["env_id"] for r in results] == ["founder/reach-center-v0", "founder/cheetah-run-v0"]
    assert "founder/cheetah-run-v0" in (out / "random_returns.md").read_text()
    frames = imageio.mimread(out / "random_rollouts.gif")
    assert len(frames) == 4


def test_video_grid_pads_and_tiles():
    a = np.full((3, 4, 4, 3), 10, np.uint8)
    b = np.full((1, 4, 4, 3), 200, np.uint8)
    grid = video_grid([a, b, a], columns=2, scale=1)
    assert grid.shape == (3, 8, 8, 3)
    assert (grid[2, :4, 4:] == 200).all()  # b holds its last frame
    assert (grid[:, 4:, 4:] == 0).all()  # empty cell
