"""Giving the freed heap back between the episodes of a dataset stage."""

import sys

import pytest

from founder_gym.common.memory import anonymous_rss_bytes, release_freed_memory
from founder_gym.data.collect import collect
from founder_gym.data.recipes import Part

MIB = 1024 * 1024


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc and /proc only")
def test_release_gives_back_a_fragmented_heap():
    if not release_freed_memory():
        pytest.skip("this C library has no malloc_trim")
    chunks = [bytearray(64 * 1024) for _ in range(2000)]  # 125 MiB on the heap, not mmap
    keep = chunks[-1]  # pins the heap's top: free() alone cannot shrink it
    del chunks
    before = anonymous_rss_bytes()
    assert release_freed_memory()
    after = anonymous_rss_bytes()
    assert before is not None and after is not None
    assert before - after > 60 * MIB, (before / MIB, after / MIB)
    assert len(keep) == 64 * 1024


def test_embed_dataset_releases_memory_after_each_episode(tmp_path, monkeypatch):
    import founder_gym.vlm.embed as embed
    from founder_gym.vlm import load_vlm
    from founder_gym.vlm.tiny_models import save_tiny_clip

    root = tmp_path / "reach-v0"
    collect("reach", [Part("random", "reach-center", 300)], root, progress=False)
    calls = []
    monkeypatch.setattr(embed, "release_freed_memory", lambda: calls.append(1) or True)
    vlm = load_vlm(
        "clip",
        model_id_or_path=str(save_tiny_clip(tmp_path / "clip")),
        local_files_only=True,
        batch_size=32,
    )
    assert embed.embed_dataset(root, vlm, progress=False)[1] == 3
    assert len(calls) == 3
