"""Cosine between a prompt and candidate captions in a VLM's text space, nearest first.

What a text prompt is closest to among the captions the VLM was trained on tells which
clips its goal will land near (``experiments/prompt_neighbours.py`` measures that on the
clips themselves).

Usage::

    python experiments/caption_similarity.py "standing on the floor like a human" \
        "the cheetah on its feet, holding still" "the cheetah upright on its back legs"
    python experiments/caption_similarity.py PROMPT CAPTION... --vlm-weights runs/vlm/mini.safetensors
"""

from __future__ import annotations

import argparse

import torch

from founder_gym.vlm import load_vlm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("prompt")
    parser.add_argument("captions", nargs="+")
    parser.add_argument("--vlm-weights", help="mini VLM weights (default: the shipped ones)")
    args = parser.parse_args()
    if not args.prompt.strip():
        parser.error("the prompt is empty")
    kwargs = {"weights": args.vlm_weights} if args.vlm_weights else {}
    vlm = load_vlm("mini", **kwargs)
    with torch.no_grad():
        text = torch.nn.functional.normalize(vlm.embed_text([args.prompt, *args.captions]), dim=-1)
    cosine = (text[1:] @ text[0]).tolist()
    print(f"{vlm.identity}: {args.prompt!r}")
    for value, caption in sorted(zip(cosine, args.captions, strict=True), reverse=True):
        print(f"{value:6.3f}  {caption}")


if __name__ == "__main__":
    main()
