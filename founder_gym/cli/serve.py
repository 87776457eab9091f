"""CLI command ``serve``: the local page where a person types a prompt and sees its goal,
the universal agent's rollout and the runs' comparison (:mod:`founder_gym.serve`)."""

from __future__ import annotations

import argparse

from rich.console import Console


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``serve`` on the ``founder-gym`` parser."""
    from founder_gym.serve.app import DEFAULT_HOST, DEFAULT_PORT

    p = sub.add_parser("serve", help="a local page: type a prompt, see its goal and a rollout")
    p.add_argument("run", help="FOUNDER run directory (holds founder.json)")
    p.add_argument("--agent", help="a saved universal agent of the run (rollouts need one)")
    p.add_argument(
        "--agents",
        nargs="*",
        help="evaluated agents for the comparison (default: those beside --agent)",
    )
    p.add_argument("--prompt-set", help="a prompt-set folder (manifest.json) to offer its videos")
    p.add_argument("--model", help="the mini VLM's weights file (default: the agent's VLM)")
    p.add_argument("--host", default=DEFAULT_HOST, help=f"address to bind (default {DEFAULT_HOST})")
    p.add_argument("--port", type=int, default=DEFAULT_PORT)
    p.add_argument("--media", help="folder of the pictures (default: a temporary folder)")
    p.set_defaults(func=_serve)


def _serve(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.serve.app import serve
    from founder_gym.serve.session import ServeSession

    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError as error:
        raise ImportError(
            f"founder-gym serve needs starlette and uvicorn: pip install 'founder-gym[serve]' ({error})"
        ) from error
    vlm = None
    if args.model:
        from founder_gym.vlm import load_vlm

        vlm = load_vlm("mini", weights=args.model)
    session = ServeSession(
        args.run, args.agent, args.agents, args.prompt_set, vlm=vlm, media=args.media
    )
    console.print(f"serving {args.run} on http://{args.host}:{args.port} (Ctrl-C stops)")
    serve(session, args.host, args.port)
    return 0
