"""What the model-free baselines (offline TD3, HILP, IQL) share: one prompt per agent, the
VLM that rewards the dataset and embeds the prompt, and an agent folder of a JSON record
beside the weights.

:class:`PromptedBaseline` holds the parts that are the same in each: the lazily loaded
VLM, the prompt's embedding and its record, the dataset's domain check, the warning when
an observation asks for another prompt, and the checks of a saved folder at ``load``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from founder_gym.agents.prompt_goals import IgnoredPrompts, prompt_digest
from founder_gym.agents.vlm_record import load_checked_vlm
from founder_gym.common.checkpoint_io import atomic_write_bytes, require_keys
from founder_gym.data.dataset import OfflineDataset


def check_prompt_type(prompt: Any) -> None:
    """Raise ``TypeError`` unless ``prompt`` is text or a uint8 ``(F, H, W, 3)`` video."""
    if isinstance(prompt, str):
        return
    if isinstance(prompt, np.ndarray) and prompt.dtype == np.uint8 and prompt.ndim == 4:
        return
    raise TypeError(
        "a prompt must be a str or a uint8 (F, H, W, 3) array, got "
        f"{type(prompt).__name__}{getattr(prompt, 'shape', '')}"
    )


class PromptedBaseline:
    """The shared half of a model-free baseline trained for one prompt.

    Subclasses name themselves (``name``, used in messages) and their folder's record
    (``config_file``) and weights (``weights_file``).

    Args:
        env_id_or_domain: the task family.
        vlm: VLM name or object (rewards and prompt embedding).
        vlm_kwargs: ``load_vlm`` arguments when ``vlm`` is a name.
        progress: progress bars.
    """

    name: ClassVar[str]
    config_file: ClassVar[str]
    weights_file: ClassVar[str]

    def __init__(
        self,
        env_id_or_domain: str,
        vlm: Any = "mini",
        vlm_kwargs: dict[str, Any] | None = None,
        progress: bool = True,
    ) -> None:
        from founder_gym.tasks import resolve_domain

        self.domain = resolve_domain(env_id_or_domain)
        self._vlm_spec, self._vlm_kwargs = vlm, dict(vlm_kwargs or {})
        self._vlm = None if isinstance(vlm, str) else vlm
        # the identity a loaded agent's VLM must have (None: whatever the spec loads)
        self._identity: str | None = None
        self.progress = progress
        self.meta: dict[str, Any] = {}
        self._ignored = IgnoredPrompts(self.name)

    @property
    def vlm(self) -> Any:
        """The VLM, loaded on first use (and checked against a loaded agent's record)."""
        if self._vlm is None:
            self._vlm = load_checked_vlm(self._vlm_spec, self._vlm_kwargs, self._identity)
        return self._vlm

    def _embed_prompt(self, prompt: str | np.ndarray) -> torch.Tensor:
        """The ``(1, D)`` VLM embedding of a text or uint8 ``(F, H, W, 3)`` video prompt.

        Raises:
            TypeError: a prompt that is neither.
        """
        check_prompt_type(prompt)
        if isinstance(prompt, str):
            return self.vlm.embed_text([prompt])
        return self.vlm.embed_video(prompt[None])

    def _open_dataset(self, dataset: str | Path | OfflineDataset) -> OfflineDataset:
        """The dataset, opened (raises ``DatasetError`` for one of another domain)."""
        data = dataset if isinstance(dataset, OfflineDataset) else OfflineDataset(dataset)
        data.check_compatible(self.domain)
        return data

    @staticmethod
    def _prompt_record(prompt: str | np.ndarray) -> dict[str, Any]:
        """The record's ``prompt`` (text, or ``"<video>"``) and ``prompt_id``."""
        return {
            "prompt": prompt if isinstance(prompt, str) else "<video>",
            "prompt_id": prompt_digest(prompt),
        }

    def _check_observation_prompt(self, observation: Any, n: int) -> None:
        """Warn, once per prompt, when one of ``n`` envs' observations asks for another
        prompt than the agent's (it acts toward its own)."""
        if self.meta.get("prompt_id") is not None:
            self._ignored.check(observation, n, self.meta["prompt_id"], self.meta["prompt"])

    def _write_record(self, path: Path) -> None:
        """Write the agent's record (``config_file``) atomically into ``path``."""
        atomic_write_bytes(path / self.config_file, json.dumps(self.meta, indent=2).encode())

    def _save_module(self, path: str | Path, module: torch.nn.Module) -> Path:
        """``path/weights_file`` (``module``'s state as safetensors) and the record."""
        from safetensors.torch import save_file

        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        tensors = {k: v.detach().contiguous().cpu() for k, v in module.state_dict().items()}
        save_file(tensors, str(path / self.weights_file))
        self._write_record(path)
        return path

    @classmethod
    def _read_record(cls, path: Path, env: str | None, keys: tuple[str, ...]) -> dict[str, Any]:
        """The saved folder's record, checked: both files present, ``keys`` in it, and the
        agent's domain ``env``'s (when given).

        Raises:
            FileNotFoundError: a file is missing.
            CheckpointError: a key is missing.
            ValueError: ``env`` of another domain.
        """
        from founder_gym.tasks import resolve_domain

        record, weights = path / cls.config_file, path / cls.weights_file
        if not record.is_file() or not weights.is_file():
            raise FileNotFoundError(
                f"{path} is not a saved {cls.name} agent ({cls.config_file} or "
                f"{cls.weights_file} missing)"
            )
        meta = json.loads(record.read_text())
        require_keys(meta, keys, record)
        if env is not None and resolve_domain(env) != meta["domain"]:
            raise ValueError(
                f"{path}: {cls.name} agent of domain {meta['domain']!r}, not "
                f"{resolve_domain(env)!r}"
            )
        return meta
