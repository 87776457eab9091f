"""World-model training speed: ms per gradient step, samples/s, peak RSS, FLOPs and GFLOP/s.

For each preset and precision (each in its own subprocess, so peak RSS is its own) it times
full gradient steps on a fixed batch (data loading excluded), counts the FLOPs of one step
(forward + backward, torch's FlopCounterMode) and splits the step into encoder, RSSM scan,
decoder and optimiser. The machine's peak is measured in the same run: a 2048^2 fp32 matmul
and a 64-channel 3x3 conv, both in fp32 and bf16 (bf16 with a 512^2 matmul: on CPUs without
AVX-512 BF16 / AMX, such as this project's AMD EPYC with AVX2 only, bf16 is emulated and two
orders of magnitude slower, so by default bf16 is timed for the tiny preset only).

    python benchmarks/wm_train.py                      # tiny and small, fp32 and bf16
    python benchmarks/wm_train.py --presets small s --steps 3 --recompute
    python benchmarks/wm_train.py --presets small paper --steps 3

Sizes: the world-model presets (``tiny``, ``small``, ``paper``) and ``s``, DreamerV3's S
size (CNN depth 32, 512 wide, batch 16x64). ``--recompute`` adds rows with the conv
activations recomputed in the backward pass (``TrainConfig.recompute``). Peak RSS is
``/usr/bin/time -v``'s maximum resident set size of a child process that runs two training
steps and nothing else (where ``/usr/bin/time`` exists; else that child's ``ru_maxrss``). The table's header says which
CPU it ran on.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import torch
from behavior_train import cpu_line

from founder_gym.worldmodel import WorldModel, preset

# Sizes the benchmark knows besides the presets: name -> (preset, model overrides, batch).
EXTRA_SIZES = {
    "s": ("small", {"cnn_depth": 32, "deter": 512, "hidden": 512, "units": 512}, (16, 64))
}
TIME_BIN = "/usr/bin/time"


def _timed(fn, repeat: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - start) / repeat


def peak_gflops() -> dict[str, float]:
    """Measured GFLOP/s of a large matmul and a conv, fp32 and bf16."""
    out = {}
    conv = torch.nn.Conv2d(64, 64, 3, padding=1, bias=False)
    with torch.no_grad():
        for name, dtype, n, batch in (("fp32", None, 2048, 32), ("bf16", torch.bfloat16, 512, 4)):
            a, b = torch.randn(n, n), torch.randn(n, n)
            x = torch.randn(batch, 64, 32, 32)
            on = dtype is not None
            with torch.autocast("cpu", dtype=dtype or torch.bfloat16, enabled=on):
                t = _timed(lambda a=a, b=b: a @ b, 3)
                out[f"matmul_{name}"] = 2 * n**3 / t / 1e9
                t = _timed(lambda x=x: conv(x), 3)
                out[f"conv_{name}"] = 2 * batch * 64 * 64 * 9 * 32 * 32 / t / 1e9
    return out


def max_rss_mb(time_report: str, default: float) -> float:
    """``/usr/bin/time -v``'s "Maximum resident set size (kbytes)" in MB."""
    for line in time_report.splitlines():
        if "Maximum resident set size" in line:
            return int(line.rsplit(":", 1)[1]) / 1024
    return default


def _batch(cfg, train, action_dim: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    b, t, s = train.batch_size, train.seq_len, cfg.image_size
    is_first = torch.zeros(b, t, dtype=torch.bool)
    is_first[:, 0] = True
    return {
        "image": torch.randint(0, 256, (b, t, s, s, 3), dtype=torch.uint8, generator=g),
        "action": torch.rand(b, t, action_dim, generator=g) * 2 - 1,
        "is_first": is_first,
        "is_terminal": torch.zeros(b, t, dtype=torch.bool),
    }


def sized(name: str):
    """The preset (model and train configs) of a preset name or an :data:`EXTRA_SIZES` name."""
    from dataclasses import replace

    if name not in EXTRA_SIZES:
        return preset(name, image_size=64)
    base, model_overrides, (batch, seq) = EXTRA_SIZES[name]
    p = preset(base, image_size=64, batch_size=batch, seq_len=seq)
    return replace(p, model=replace(p.model, **model_overrides))


def _setup(name: str, precision: str, channels_last: bool, recompute: bool):
    """The preset, a fresh model, its Adam and a fixed batch of one benchmark row."""
    p = sized(name)
    torch.manual_seed(0)
    model = WorldModel(p.model, 6, precision)
    model.set_channels_last(channels_last)
    model.recompute = recompute
    opt = torch.optim.Adam(model.parameters(), lr=p.train.lr, eps=p.train.eps)
    return p, model, opt, _batch(p.model, p.train, 6)


def train_only(name: str, precision: str, channels_last: bool, recompute: bool) -> None:
    """Two training steps and nothing else: the process whose peak RSS is reported."""
    _, model, opt, batch = _setup(name, precision, channels_last, recompute)
    for _ in range(2):
        loss, _, _ = model.loss(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    print(json.dumps({"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def measure(name: str, precision: str, steps: int, channels_last: bool, recompute: bool) -> dict:
    """Time one preset/precision in this process."""
    from torch.utils.flop_counter import FlopCounterMode

    p, model, opt, batch = _setup(name, precision, channels_last, recompute)

    def step() -> None:
        loss, _, _ = model.loss(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), p.train.grad_clip)
        opt.step()

    step()
    with FlopCounterMode(display=False) as counter:
        loss, _, _ = model.loss(batch)
        loss.backward()
    flops = counter.get_total_flops()
    seconds = _timed(step, steps)

    # Where the time goes: forward + backward of each part alone.
    images, actions, first = batch["image"], batch["action"], batch["is_first"]
    with torch.no_grad():
        embed = model.embed(images)
        post, _ = model.rssm.observe(embed, actions, first)
    feat_parts = post.detach()

    def encoder() -> None:
        model.embed(images).sum().backward()

    def scan() -> None:
        e = embed.detach().requires_grad_()
        q, pr = model.rssm.observe(e, actions, first)
        (q.feat.sum() + model.rssm.kl_loss(q, pr)[0].sum()).backward()

    def decoder() -> None:
        feat_parts.deter.requires_grad_()
        model.decode(feat_parts).square().sum().backward()

    parts = {
        "encoder": _timed(encoder, steps),
        "rssm": _timed(scan, steps),
        "decoder": _timed(decoder, steps),
        "optimizer": _timed(opt.step, steps),
    }
    return {
        "preset": name,
        "precision": precision + ("+cl" if channels_last else "") + ("+rc" if recompute else ""),
        "ms_per_step": seconds * 1e3,
        "samples_per_s": p.train.batch_size * p.train.seq_len / seconds,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "gflop_per_step": flops / 1e9,
        "gflops": flops / seconds / 1e9,
        "parts_ms": {k: v * 1e3 for k, v in parts.items()},
        "params_m": sum(x.numel() for x in model.parameters()) / 1e6,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--presets", nargs="+", default=["tiny", "small"])
    parser.add_argument("--precisions", nargs="+", default=["fp32", "bf16"])
    parser.add_argument(
        "--bf16-presets", nargs="+", default=["tiny"], help="presets timed in bf16 (default: tiny)"
    )
    parser.add_argument("--channels-last", action="store_true", help="also time channels-last")
    parser.add_argument(
        "--recompute", action="store_true", help="also time with recomputed conv activations"
    )
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--child-rss", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_rss:
        name, precision, cl, rc = args.child_rss.split(":")
        train_only(name, precision, cl == "1", rc == "1")
        return
    if args.child:
        name, precision, cl, rc = args.child.split(":")
        print(json.dumps(measure(name, precision, args.steps, cl == "1", rc == "1")))
        return
    peak = peak_gflops()
    print(f"CPU: {cpu_line()}")
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print("measured peak GFLOP/s: " + ", ".join(f"{k} {v:.0f}" for k, v in peak.items()))
    print()
    header = "| preset | precision | params (M) | ms/step | samples/s | peak RSS (MB) | GFLOP/step | GFLOP/s | % of peak | encoder | RSSM scan | decoder | optimizer |"
    print(header)
    print("|---|---" + "|---:" * 11 + "|")
    layouts = ["0", "1"] if args.channels_last else ["0"]
    recomputes = ["0", "1"] if args.recompute else ["0"]
    runs = [
        (name, precision, cl, rc)
        for name in args.presets
        for precision in args.precisions
        if precision != "bf16" or name in args.bf16_presets
        for cl in layouts
        for rc in recomputes
    ]
    for name, precision, cl, rc in runs:
        key = f"{name}:{precision}:{cl}:{rc}"
        command = [sys.executable, __file__, "--child", key, "--steps", str(args.steps)]
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        r = json.loads(done.stdout.strip().splitlines()[-1])
        # Peak RSS of a process that only trains (the timing child also counts FLOPs and
        # times the parts, which hold more memory than training does).
        command = [sys.executable, __file__, "--child-rss", key]
        timed = Path(TIME_BIN).exists()
        if timed:
            command = [TIME_BIN, "-v", *command]
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        own = json.loads(done.stdout.strip().splitlines()[-1])["peak_rss_mb"]
        r["peak_rss_mb"] = max_rss_mb(done.stderr, own) if timed else own
        ref = max(peak[f"matmul_{precision}"], peak[f"conv_{precision}"])
        parts = r["parts_ms"]
        print(
            f"| {r['preset']} | {r['precision']} | {r['params_m']:.2f} | {r['ms_per_step']:.0f} | "
            f"{r['samples_per_s']:.0f} | {r['peak_rss_mb']:.0f} | {r['gflop_per_step']:.1f} | "
            f"{r['gflops']:.1f} | {100 * r['gflops'] / ref:.0f}% | "
            + " | ".join(f"{parts[k]:.0f} ms" for k in ("encoder", "rssm", "decoder", "optimizer"))
            + " |"
        )
    print()
    print(
        "% of peak: achieved GFLOP/s over the best measured peak (matmul or conv) of that precision."
    )
    print("Parts: forward + backward of each alone (the optimizer: Adam's step).")


if __name__ == "__main__":
    main()
