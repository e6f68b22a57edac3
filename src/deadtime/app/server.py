"""The app's server: one page, its assets served locally, and a WebSocket per tab.

Each tab opens one WebSocket and is one session with its own loop, results and
tuning run; nothing is shared between tabs (``deadtime.app.session`` has the
protocol). Downloads (``/download/{session}/{name}``) are made from the session's
current loop and last tuning.

Every request passes ``guard.Guard`` first (Host, Origin, token); the server
holds at most ``Limits.max_sessions`` sessions (one more gets ``refused`` with
the reason, then the socket closes) and ``Limits.max_tuning`` tuning processes,
one of them kept warm for the next tuning (``jobs.Workers``).
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
from collections.abc import AsyncIterator, Callable, Iterator
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, WebSocket
from fastapi.responses import FileResponse, HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

from deadtime.app.guard import LOG, Access, Guard
from deadtime.app.limits import Limits
from deadtime.app.loop import starting_gains
from deadtime.app.session import AppState, Connection, Session
from deadtime.errors import DeadtimeError

STATIC = Path(__file__).parent / "static"
#: Seconds between checks for a warm process idle too long.
REAP_EVERY = 10.0


def plotly_bundle() -> Path:
    """Plotly.js as the ``plotly`` package ships it (served locally: no CDN)."""
    import plotly

    return Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


def _lifespan(state: AppState) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """Stop a warm process idle too long, every ``REAP_EVERY`` s; all of them at the end."""

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        async def reaper() -> None:
            while True:
                await asyncio.sleep(REAP_EVERY)
                await asyncio.to_thread(state.workers.reap)

        task = asyncio.create_task(reaper())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            await asyncio.to_thread(state.workers.close)

    return lifespan


def create_app(plant: str = "G2", structure: str = "msp-pipd", *, access: Access,
               limits: Limits | None = None) -> Guard:
    """The application behind its guard; ``plant`` and ``structure`` are the page's
    start, ``access`` says who may use it, ``limits`` how much (``Limits()``)."""
    from deadtime.plant import get_plant

    start = {"plant": plant, "structure": structure,
             "gains": starting_gains(get_plant(plant), structure)}
    state = AppState(access, limits or Limits())
    app = FastAPI(title="deadtime", docs_url=None, redoc_url=None, openapi_url=None,
                  lifespan=_lifespan(state))
    app.state.deadtime = state
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/")
    def index() -> HTMLResponse:
        html = (STATIC / "index.html").read_text(encoding="utf-8")
        return HTMLResponse(html.replace("__START__", json.dumps(start).replace("<", "\\u003c")))

    @app.get("/vendor/plotly.min.js")
    def plotly_js() -> FileResponse:
        return FileResponse(plotly_bundle(), media_type="text/javascript")

    @app.get("/favicon.ico")
    def favicon() -> Response:
        return Response(status_code=204)

    @app.get("/download/{sid}/{name}")
    def download(sid: str, name: str) -> Response:
        session = state.sessions.get(sid)
        if session is None or session.loop is None:
            raise HTTPException(404, "no such session (reload the page)")
        try:
            body, media = _download(session, name)
        except DeadtimeError as exc:
            raise HTTPException(400, str(exc)) from None
        return Response(body, media_type=media,
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})

    @app.websocket("/ws")
    async def socket(ws: WebSocket) -> None:
        await Connection(ws, state).serve()

    return Guard(app, access)


def _download(session: Session, name: str) -> tuple[bytes, str]:
    """The file ``name`` of the session's loop (``DeadtimeError`` if it cannot be made)."""
    from deadtime.files import json_text

    loop = session.loop
    assert loop is not None
    if name == "result.json":
        if session.tuned is None:
            raise DeadtimeError("nothing tuned yet in this page: run a tuning first")
        return (json_text(session.tuned, indent=1) + "\n").encode(), "application/json"
    if name in ("design.html", "design-controller.json"):
        design = session.design
        if design is None:
            raise DeadtimeError("nothing designed yet in this page: run a design first")
        if name == "design.html":
            return str(design["report"]).encode(), "text/html"
        if design.get("controller") is None:
            raise DeadtimeError("the design recommended no controller")
        return (json_text(design["controller"], indent=1) + "\n").encode(), "application/json"
    if name == "response.csv":
        return loop.evaluate().response.to_csv(0).encode(), "text/csv"
    if name == "response.png":
        from deadtime.report.tune import response_figure

        fig = response_figure(loop.evaluate().response,
                              f"{loop.structure.describe()} on {loop.plant}",
                              loop.structure.title)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=120)
        return buffer.getvalue(), "image/png"
    if name in ("controller.py", "controller.h", "controller.c"):
        from deadtime.codegen.export import filtered, render
        from deadtime.codegen.law import discrete_law

        law = discrete_law(loop.plant, filtered(loop.structure), loop.gains,
                           dt=loop.scenario.dt,
                           u_min=loop.scenario.u_min, u_max=loop.scenario.u_max)
        files = render(law, "python" if name.endswith(".py") else "c", "controller")
        return files[name].encode(), "text/plain"
    raise DeadtimeError(f"no download named {name!r}")


def state_of(app: Guard) -> AppState:
    """The sessions, workers and limits of an app ``create_app`` made."""
    inner = app.app
    assert isinstance(inner, FastAPI)
    state: AppState = inner.state.deadtime
    return state


def _config(app: Guard, access: Access, limits: Limits) -> Any:
    import uvicorn

    return uvicorn.Config(app, host=access.host, port=access.port, log_level="warning",
                          ws_max_size=limits.frame_bytes)


@dataclass(frozen=True)
class LocalApp:
    """A running app: the address to open (with its token) and its state."""

    url: str
    state: AppState


@contextlib.contextmanager
def background_server(plant: str = "G2", structure: str = "msp-pipd", port: int = 0,
                      limits: Limits | None = None) -> Iterator[LocalApp]:
    """The app on a local port (a free one by default) in a thread, with a fresh token.

    For tests, benchmarks and notebooks; ``deadtime app`` runs it in the foreground.
    """
    import socket
    import threading
    import time

    import uvicorn

    if port == 0:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
    access = Access(port)
    limits = limits or Limits()
    app = create_app(plant, structure, access=access, limits=limits)
    server = uvicorn.Server(_config(app, access, limits))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20.0
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise DeadtimeError(f"the app server did not start on port {port}")
        time.sleep(0.05)
    try:
        yield LocalApp(access.url(), state_of(app))
    finally:
        server.should_exit = True
        thread.join(timeout=10.0)


def serve(access: Access, limits: Limits, plant: str = "G2",
          structure: str = "msp-pipd") -> None:
    """Run the app until interrupted (``deadtime app``)."""
    import logging

    import uvicorn

    if not LOG.handlers:  # the guard's refusals, one line each, on stderr
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("deadtime app: %(message)s"))
        LOG.addHandler(handler)
        LOG.setLevel(logging.INFO)
    app = create_app(plant, structure, access=access, limits=limits)
    uvicorn.Server(_config(app, access, limits)).run()
