"""Precision chosen by the machine: the probe, its cache, the override and autocast."""

from __future__ import annotations

import json

import pytest
import torch

from founder_gym.common import precision
from founder_gym.grounding.config import DistanceConfig
from founder_gym.worldmodel.config import TrainConfig


@pytest.fixture
def fresh_probe(monkeypatch, tmp_path):
    """No override, an empty cache folder, no choice remembered by this process."""
    monkeypatch.delenv(precision.ENV_OVERRIDE, raising=False)
    monkeypatch.setenv(precision.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(precision, "_CHOICES", {})
    return tmp_path / "precision.json"


def test_explicit_precisions_are_used_as_given():
    assert precision.resolve("fp32").precision == "fp32"
    choice = precision.resolve("bf16")
    assert (choice.precision, choice.source, choice.describe()) == ("bf16", "config", "bf16")


def test_auto_probes_once_then_reads_the_cache(fresh_probe, monkeypatch):
    first = precision.resolve("auto")
    assert first.source == "probe" and first.requested == "auto"
    assert first.speedup is not None and first.speedup > 0
    expected = "bf16" if first.speedup >= precision.BF16_MIN_SPEEDUP else "fp32"
    assert first.precision == expected
    assert f"probe {first.speedup:.2g}x fp32" in first.describe()
    cached = json.loads(fresh_probe.read_text())
    assert list(cached.values()) == [pytest.approx(first.speedup)]
    # a new process (nothing remembered) takes the cached answer without probing
    monkeypatch.setattr(precision, "_CHOICES", {})
    monkeypatch.setattr(precision, "probe_speedup", lambda device: pytest.fail("probed again"))
    again = precision.resolve("auto")
    assert (again.precision, again.source) == (first.precision, "cache")


@pytest.mark.parametrize(("speedup", "chosen"), [(0.05, "fp32"), (1.1, "fp32"), (2.5, "bf16")])
def test_the_choice_follows_the_measured_speedup(fresh_probe, monkeypatch, speedup, chosen):
    monkeypatch.setattr(precision, "probe_speedup", lambda device: speedup)
    assert precision.resolve("auto").precision == chosen


def test_a_stage_workload_is_timed_only_where_bf16_is_within_reach(fresh_probe, monkeypatch):
    calls = []

    def workload() -> None:
        calls.append(torch.rand(()))  # draws from the torch stream

    monkeypatch.setattr(precision, "probe_speedup", lambda device: 0.05)  # an emulating CPU
    assert precision.resolve("auto", workload=workload, name="step").speedup == 0.05
    assert calls == []
    monkeypatch.setattr(precision, "_CHOICES", {})
    fresh_probe.unlink()  # another machine
    monkeypatch.setattr(precision, "probe_speedup", lambda device: 3.0)
    torch.manual_seed(7)
    expected = torch.rand(())
    torch.manual_seed(7)
    choice = precision.resolve("auto", workload=workload, name="step")
    assert len(calls) == 2 * precision.PROBE_REPEATS and choice.source == "probe"
    assert torch.rand(()) == expected  # the probe left the random stream where it was
    with pytest.raises(ValueError, match="needs a name"):
        monkeypatch.setattr(precision, "_CHOICES", {})
        precision.resolve("auto", workload=workload)


def test_override_and_bad_values(monkeypatch):
    monkeypatch.setenv(precision.ENV_OVERRIDE, "bf16")
    choice = precision.resolve("auto")
    assert (choice.precision, choice.source) == ("bf16", "override")
    monkeypatch.setenv(precision.ENV_OVERRIDE, "fp16")
    with pytest.raises(ValueError, match="fp16"):
        precision.resolve("auto")
    with pytest.raises(ValueError, match="'half'"):
        precision.resolve("half")
    with pytest.raises(ValueError, match=r"precision.*'fp16'"):
        TrainConfig(precision="fp16")
    with pytest.raises(ValueError, match=r"DistanceConfig\.precision"):
        DistanceConfig(precision="int8")


def test_autocast_runs_matmuls_in_the_chosen_precision():
    a = torch.randn(4, 4)
    with precision.autocast("bf16"):
        assert (a @ a).dtype == torch.bfloat16
    with precision.autocast("fp32"):
        assert (a @ a).dtype == torch.float32
    with precision.autocast(precision.resolve("auto")):  # fp32 in tests (the override)
        assert (a @ a).dtype == torch.float32
