"""Data-parallel training over processes with ``torch.distributed``.

Launched as ``torchrun --nproc-per-node N founder-gym pretrain wm ...`` (or ``mapping``,
``distance``, ``learn``), every rank trains the same model on its own shard of each batch:

* the stage's config gives the **global** batch; batch ``k`` is drawn exactly as a single
  process draws it (from ``(seed, k)``) and rank ``r`` keeps rows ``r*B/N .. (r+1)*B/N``
  (:func:`shard`), so N ranks see together what one process would see;
* after ``backward`` the gradients are averaged over ranks with one ``all_reduce`` of a
  flat bucket (:func:`average_gradients`, DistributedDataParallel's algorithm; the stages
  call module methods such as ``loss`` and ``imagine``, not ``forward``, so the reduction
  sits in the shared gradient step instead of a ``DistributedDataParallel`` wrapper); the
  averaged gradient of per-shard means is the gradient of the global mean, so clipping and
  Adam act as in one process;
* batch statistics (the behaviour learner's return percentiles) are taken over the
  gathered global batch (:func:`gather`);
* rank 0 alone writes checkpoints, configs, logs and diagnostics; every rank resumes
  from the same checkpoint (resume with the same number of ranks).

Backends: gloo on CPU, NCCL on GPUs. A single process (no ``WORLD_SIZE`` or 1) runs none of
this: every helper is then a no-op.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

log = logging.getLogger("founder_gym")


@dataclass(frozen=True)
class Context:
    """This process's place: ``rank`` of ``world_size``, ``local_rank`` on its machine."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    backend: str = ""

    @property
    def is_main(self) -> bool:
        """Rank 0: the one that writes files."""
        return self.rank == 0

    @property
    def active(self) -> bool:
        return self.world_size > 1


_CONTEXT = Context()


def init_from_env(device: str | torch.device = "cpu") -> Context:
    """Join the process group torchrun describes in the environment (``RANK``,
    ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``, ``MASTER_PORT``); a no-op for a single
    process. Idempotent.

    Raises:
        ValueError: a malformed ``WORLD_SIZE`` / ``RANK``.
    """
    global _CONTEXT
    if _CONTEXT.active:
        return _CONTEXT
    raw = {k: os.environ.get(k, "") for k in ("WORLD_SIZE", "RANK", "LOCAL_RANK")}
    try:
        world = int(raw["WORLD_SIZE"] or 1)
        rank = int(raw["RANK"] or 0)
        local = int(raw["LOCAL_RANK"] or rank)
    except ValueError as error:
        raise ValueError(f"bad torchrun environment {raw}") from error
    if world < 1 or not 0 <= rank < world:
        raise ValueError(f"bad torchrun environment {raw}: need 0 <= RANK < WORLD_SIZE")
    if world == 1:
        return _CONTEXT
    device = torch.device(device)
    backend = "nccl" if device.type == "cuda" else "gloo"
    if device.type == "cuda":
        torch.cuda.set_device(local)
    if not dist.is_initialized():
        dist.init_process_group(backend)
    _CONTEXT = Context(rank, world, local, backend)
    return _CONTEXT


def context() -> Context:
    """The current process's context (single process until :func:`init_from_env`)."""
    return _CONTEXT


def is_main() -> bool:
    """True on rank 0 and in a single process."""
    return _CONTEXT.is_main


def barrier() -> None:
    """Wait for every rank (no-op in a single process)."""
    if _CONTEXT.active:
        dist.barrier()


def shard(global_batch: int) -> slice:
    """The rows of a global batch of ``global_batch`` this rank trains on.

    Raises:
        ValueError: the global batch does not split evenly over the ranks.
    """
    world = _CONTEXT.world_size
    if global_batch % world:
        raise ValueError(
            f"global batch {global_batch} does not split over {world} ranks; "
            f"use a batch size divisible by {world}"
        )
    part = global_batch // world
    return slice(_CONTEXT.rank * part, (_CONTEXT.rank + 1) * part)


def average_gradients(parameters: list[torch.nn.Parameter]) -> None:
    """Average the ``.grad`` of ``parameters`` over ranks (one flat all_reduce)."""
    if not _CONTEXT.active:
        return
    params = [p for p in parameters if p.requires_grad]
    grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in params]
    flat = torch.cat([g.reshape(-1) for g in grads])
    dist.all_reduce(flat)
    flat /= _CONTEXT.world_size
    offset = 0
    for p, g in zip(params, grads, strict=True):
        n = g.numel()
        p.grad = flat[offset : offset + n].view_as(p).clone()
        offset += n


def broadcast_parameters(module: torch.nn.Module) -> None:
    """Give every rank rank 0's weights and buffers (after building or loading)."""
    if not _CONTEXT.active:
        return
    with torch.no_grad():
        for tensor in list(module.parameters()) + list(module.buffers()):
            dist.broadcast(tensor.data, 0)


def gather(tensor: torch.Tensor) -> torch.Tensor:
    """The rank shards of ``tensor`` concatenated along dim 0 in rank order (no gradient);
    ``tensor`` itself in a single process."""
    if not _CONTEXT.active:
        return tensor
    local = tensor.detach().contiguous()
    parts = [torch.empty_like(local) for _ in range(_CONTEXT.world_size)]
    dist.all_gather(parts, local)
    return torch.cat(parts, 0)


def mean_over_ranks(values: dict[str, float]) -> dict[str, float]:
    """Per-key mean of logged scalars over ranks (``values`` itself in a single process)."""
    if not _CONTEXT.active or not values:
        return values
    keys = sorted(values)
    flat = torch.tensor([float(values[k]) for k in keys], dtype=torch.float64)
    dist.all_reduce(flat)
    flat /= _CONTEXT.world_size
    return dict(zip(keys, flat.tolist(), strict=True))


def describe(precision: str, device: str | torch.device, global_batch: str) -> str:
    """The line each trained stage prints at start, e.g. ``precision bf16 (probe 2.3x
    fp32), device cpu, world size 2, global batch 16x32``."""
    return (
        f"precision {precision}, device {torch.device(device)}, "
        f"world size {_CONTEXT.world_size}, global batch {global_batch}"
    )


def announce(stage: str, line: str) -> None:
    """Print a stage's start-up line once (rank 0) and log it."""
    if is_main():
        print(f"{stage}: {line}", flush=True)
    log.info("%s: %s", stage, line)
