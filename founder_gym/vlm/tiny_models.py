"""Tiny randomly initialised Hugging Face models saved to disk: they exercise the real
loading code of the X-CLIP and CLIP backends in tests and benchmarks, offline."""

from __future__ import annotations

from pathlib import Path

WORDS = [
    "[PAD]",
    "[UNK]",
    "[BOS]",
    "[EOS]",
    "a",
    "robot",
    "runs",
    "stands",
    "flips",
    "fast",
    "the",
    "cheetah",
    "walker",
]


def save_tiny_tokenizer(directory: Path) -> None:
    """A whitespace word-level tokenizer with BOS/EOS, saved in transformers' format."""
    from tokenizers import Tokenizer, models, pre_tokenizers, processors
    from transformers import PreTrainedTokenizerFast

    vocab = {w: i for i, w in enumerate(WORDS)}
    tok = Tokenizer(models.WordLevel(vocab, unk_token="[UNK]"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    tok.post_processor = processors.TemplateProcessing(
        single="[BOS] $A [EOS]", special_tokens=[("[BOS]", 2), ("[EOS]", 3)]
    )
    fast = PreTrainedTokenizerFast(
        tokenizer_object=tok,
        pad_token="[PAD]",
        unk_token="[UNK]",
        bos_token="[BOS]",
        eos_token="[EOS]",
    )
    fast.save_pretrained(directory)


def _text_config() -> dict:
    return dict(
        vocab_size=len(WORDS),
        hidden_size=32,
        intermediate_size=37,
        num_hidden_layers=1,
        num_attention_heads=2,
        max_position_embeddings=16,
        bos_token_id=2,
        eos_token_id=3,
        pad_token_id=0,
    )


def _vision_config(**extra) -> dict:
    return dict(
        hidden_size=32,
        intermediate_size=37,
        num_hidden_layers=1,
        num_attention_heads=2,
        image_size=32,
        patch_size=16,
        **extra,
    )


def save_tiny_xclip(directory: Path, frames: int = 8) -> Path:
    """A tiny ``XCLIPModel`` and tokenizer in ``directory``."""
    from transformers import XCLIPConfig, XCLIPModel

    config = XCLIPConfig(
        text_config=_text_config(),
        vision_config=_vision_config(
            num_frames=frames,
            mit_hidden_size=32,
            mit_intermediate_size=37,
            mit_num_hidden_layers=1,
            mit_num_attention_heads=2,
        ),
        projection_dim=32,
        prompt_layers=1,
        prompt_attention_heads=2,
        prompt_num_attention_heads=2,
    )
    XCLIPModel(config).save_pretrained(directory)
    save_tiny_tokenizer(directory)
    return directory


def save_tiny_clip(directory: Path) -> Path:
    """A tiny ``CLIPModel`` and tokenizer in ``directory``."""
    from transformers import CLIPConfig, CLIPModel

    config = CLIPConfig(
        text_config=_text_config(), vision_config=_vision_config(), projection_dim=16
    )
    CLIPModel(config).save_pretrained(directory)
    save_tiny_tokenizer(directory)
    return directory
