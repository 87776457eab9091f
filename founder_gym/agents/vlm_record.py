"""How a saved agent names its VLM, so that loading it finds the same model again.

``agent.json``'s ``vlm`` holds the backend name (``mini``, ``xclip``, ...), the VLM's
identity (a hash of its weights) and, for a mini VLM loaded from another file than the
shipped one, that file. A VLM loaded lazily from this record is checked against the
identity: a different model would ground prompts in another embedding space.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def vlm_record(vlm: Any, spec: Any, kwargs: dict[str, Any], identity: str) -> dict[str, Any]:
    """The ``vlm`` entry of ``agent.json``.

    Args:
        vlm: the loaded VLM, or None when the agent never needed it (then ``spec`` and
            ``kwargs`` are recorded as given).
        spec: the name or object the agent was made with.
        kwargs: the ``load_vlm`` arguments it was made with.
        identity: the VLM's identity.
    """
    if vlm is None:
        record = {"name": spec, **kwargs}
    else:
        name = getattr(vlm, "name", type(vlm).__name__)
        record = {"name": name}
        weights = getattr(vlm, "weights", None)
        if name == "mini" and weights is not None and not getattr(vlm, "shipped", True):
            record["weights"] = str(Path(weights).resolve())
    return {**record, "identity": identity}


def load_checked_vlm(spec: str, kwargs: dict[str, Any], identity: str | None) -> Any:
    """``load_vlm(spec, **kwargs)``, refusing a model whose identity is not ``identity``.

    Raises:
        ValueError: another VLM than the one the agent was grounded in.
    """
    from founder_gym.vlm import load_vlm

    vlm = load_vlm(spec, **kwargs)
    if identity is not None and vlm.identity != identity:
        raise ValueError(
            f"the agent was grounded in VLM {identity!r}; {spec!r} {kwargs or ''} is "
            f"{vlm.identity!r}: pass the agent's VLM (Founder.load(..., vlm=...))"
        )
    return vlm
