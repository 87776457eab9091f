"""The demo pipeline end to end at toy size: every stage, the table, the report, reuse."""

import json

import pytest
from rich.console import Console

from founder_gym.data.recipes import Part
from founder_gym.demo import DemoConfig, run_demo

TINY_STEPS = {
    "wm": 60,
    "aligner": 30,
    "mapping": 40,
    "distance": 40,
    "behavior": 20,
    "universal": 10,
}


def test_demo_runs_every_stage_and_reuses_them(tmp_path):
    config = DemoConfig(
        out_dir=tmp_path,
        domain="reach",
        parts=(Part("random", "reach-center", 1500),),
        tasks=("reach-top-left", "reach-bottom-right"),
        td3_tasks=("reach-top-left",),
        preset="tiny",
        stage_steps=TINY_STEPS,
        pretrained=None,
        td3_preset="tiny",
        td3_steps=10,
        episodes=2,
        image_size=32,
        env_kwargs={"image_size": 32},
        universal_prompts=(("park the dot up in the left corner", "reach-top-left"),),
    )
    console = Console(record=True, width=200)
    report = run_demo(config, console)
    printed = console.export_text()
    assert "FOUNDER" in printed and "TD3" in printed and "random" in printed
    result = json.loads((tmp_path / "results" / "comparison.json").read_text())
    assert set(result["methods"]) == {"FOUNDER", "FOUNDER (universal)", "TD3", "random"}
    assert result["cells"]["reach-bottom-right"]["FOUNDER (universal)"]["seeds"] == 1
    assert "the universal policy on prompts" in printed
    assert "park the dot up in the left corner" in printed
    assert result["cells"]["reach-top-left"]["TD3"]["seeds"] == 1
    assert result["cells"]["reach-bottom-right"]["TD3"] is None  # TD3 learns one task
    page = report.read_text()
    assert "## Agents" in page and "founder-reach-top-left" in page
    for name in ("founder-reach-top-left", "td3-reach-top-left", "random-reach-bottom-right"):
        assert list((tmp_path / "agents" / name / "eval").glob("*.json")), name

    wm_state = (tmp_path / "founder" / "wm" / "checkpoint" / "state.json").read_text()
    again = Console(record=True, width=200)
    run_demo(config, again)  # every stage is reused
    text = again.export_text()
    assert "reusing" in text and "universal policy: reusing" in text
    assert (tmp_path / "founder" / "wm" / "checkpoint" / "state.json").read_text() == wm_state


def test_demo_config_names_a_missing_bundle_and_a_td3_task_it_does_not_learn(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no pretraining bundle at .*--from-scratch"):
        DemoConfig(out_dir=tmp_path, pretrained=tmp_path / "nowhere")
    with pytest.raises(ValueError, match=r"td3_tasks \['cheetah-flip'\]"):
        DemoConfig(out_dir=tmp_path, td3_tasks=("cheetah-flip",))
    assert (DemoConfig().pretrained / "pretraining.json").is_file()  # the shipped bundle
