"""``founder-gym serve``: the page's web server (Starlette on uvicorn, bound to 127.0.0.1).

Routes::

    GET  /                    the page (page.html)
    GET  /api/info            run, tasks and their prompts, prompt videos, agent
    POST /api/goal            a prompt's goal picture            -> a job
    POST /api/rollout?task=T  the universal agent on task T       -> a job
    GET  /api/jobs/{id}       a job's state, progress and result (or error)
    GET  /api/comparison      the evaluated agents' table and bar chart
    GET  /media/{name}        a picture the jobs wrote

A prompt is the JSON body ``{"prompt": "text"}`` or ``{"video": "name"}`` (a prompt-set
video), or an uploaded file as the raw body (``Content-Type: application/octet-stream``,
its name in ``X-Filename``). Bad input is answered 400 (413 when too large) and a job
submitted while one runs 409, each with ``{"error": message}``; the server keeps serving.
"""

from __future__ import annotations

import itertools
import json
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import Any

from founder_gym.serve.inputs import BadInputError, check_upload_size, text_prompt, video_prompt
from founder_gym.serve.jobs import BusyError, JobRunner
from founder_gym.serve.session import Prompt, ServeSession

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000
UPLOAD_TYPE = "application/octet-stream"


def page_html() -> str:
    """The page's HTML (one file, its script inline)."""
    return resources.files("founder_gym.serve").joinpath("page.html").read_text()


def create_app(session: ServeSession, runner: JobRunner | None = None) -> Any:
    """The Starlette application serving ``session``."""
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
    from starlette.routing import Route

    runner = runner or JobRunner()
    tags = itertools.count(1)

    def refused(error: Exception, status: int) -> JSONResponse:
        return JSONResponse({"error": str(error)}, status_code=status)

    async def read_prompt(request: Request) -> Prompt:
        if request.headers.get("content-type", "").startswith(UPLOAD_TYPE):
            declared = request.headers.get("content-length")
            check_upload_size(int(declared) if declared and declared.isdigit() else None)
            body = bytearray()
            async for chunk in request.stream():
                body += chunk
                check_upload_size(len(body))
            return video_prompt(bytes(body), request.headers.get("x-filename", "upload"))
        try:
            data = json.loads(await request.body() or b"{}")
        except json.JSONDecodeError as error:
            raise BadInputError(f"the request body is not JSON ({error})") from error
        if not isinstance(data, dict):
            raise BadInputError("the request body must be a JSON object")
        if data.get("video"):
            return session.prompt_video(str(data["video"]))
        return text_prompt(data.get("prompt", ""))

    async def index(request: Request) -> Response:
        return HTMLResponse(page_html())

    async def info(request: Request) -> Response:
        return JSONResponse(session.info())

    async def goal(request: Request) -> Response:
        prompt = await read_prompt(request)
        tag = f"g{next(tags)}"
        job = runner.submit("goal", lambda progress: session.goal(prompt, tag, progress))
        return JSONResponse(job.to_json(), status_code=202)

    async def rollout(request: Request) -> Response:
        task = request.query_params.get("task", "")
        seed_text = request.query_params.get("seed", "0")
        if not seed_text.isdigit():
            raise BadInputError(f"seed must be a non-negative integer, got {seed_text!r}")
        session.check_task(task)
        prompt = await read_prompt(request)
        tag, seed = f"r{next(tags)}", int(seed_text)
        job = runner.submit(
            "rollout", lambda progress: session.rollout(prompt, task, tag, seed, progress)
        )
        return JSONResponse(job.to_json(), status_code=202)

    async def bad_input(request: Request, error: Exception) -> Response:
        return refused(error, getattr(error, "status", 400))

    async def busy(request: Request, error: Exception) -> Response:
        return refused(error, 409)

    async def job(request: Request) -> Response:
        found = runner.get(int(request.path_params["job_id"]))
        if found is None:
            return refused(KeyError(f"no job {request.path_params['job_id']}"), 404)
        return JSONResponse(found.to_json())

    async def comparison(request: Request) -> Response:
        return JSONResponse(session.comparison())

    async def media(request: Request) -> Response:
        name = Path(request.path_params["name"]).name  # no folders: the media folder only
        path = session.media / name
        if not path.is_file():
            return refused(FileNotFoundError(f"no picture {name!r}"), 404)
        return FileResponse(path)

    return Starlette(
        routes=[
            Route("/", index),
            Route("/api/info", info),
            Route("/api/goal", goal, methods=["POST"]),
            Route("/api/rollout", rollout, methods=["POST"]),
            Route("/api/jobs/{job_id:int}", job),
            Route("/api/comparison", comparison),
            Route("/media/{name}", media),
        ],
        exception_handlers={BadInputError: bad_input, BusyError: busy},
    )


def serve(session: ServeSession, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
    """Serve the page until interrupted."""
    import uvicorn

    uvicorn.run(create_app(session), host=host, port=port, log_level="warning")


@contextmanager
def background_server(
    session: ServeSession, host: str = DEFAULT_HOST, port: int = 0, timeout: float = 30.0
) -> Iterator[str]:
    """Serve the page from a thread of this process (tests, screenshots); yields its URL.
    ``port`` 0 takes a free one.

    Raises:
        RuntimeError: the server did not start within ``timeout`` seconds.
    """
    import uvicorn

    if port == 0:
        with socket.socket() as probe:
            probe.bind((host, 0))
            port = probe.getsockname()[1]
    config = uvicorn.Config(create_app(session), host, port, log_level="error")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.time() + timeout
    while not server.started and thread.is_alive() and time.time() < deadline:
        time.sleep(0.05)
    if not server.started:
        server.should_exit = True
        raise RuntimeError(f"the page's server did not start on {host}:{port}")
    try:
        yield f"http://{host}:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout)
