"""One tab's WebSocket: its session, and the messages it answers.

Messages from the page:

* ``evaluate`` {seq, page}: recompute the loop (only the newest pending request
  is computed: a slider dragged faster than the server redraws skips the stale
  ones); answered by ``evaluated`` {seq, ...} or ``invalid`` {seq, field, message};
* ``tune`` {page, optimizer, iterations, pop_size, seed, delay_range}: start a
  tuning run in a process of the server's (``jobs.Workers``); ``progress``, then
  ``tuned`` or ``tune_error`` or ``cancelled``;
* ``cancel``: stop the run; ``identify`` {csv, model, initial}: fit a model to a
  record, answered by ``identified`` or ``invalid``; ``design`` {csv, model,
  initial, ms}: ``deadtime design`` on a record in a process of the server's,
  ``designing`` then ``designed`` (the words, the ranked candidates; the report and
  the pick's controller.json as downloads) or ``tune_error``; ``start`` {page}:
  starting gains for a new plant or structure.

The server says ``hello`` first (the session's id, the structures, optimizers and
limits), or ``refused`` when it has its limit of tabs open. Closing the tab closes
the socket, which kills its run.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import secrets
import tempfile
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path

from fastapi import WebSocket, WebSocketDisconnect

from deadtime.app.guard import LOG, Access
from deadtime.app.jobs import (
    DesignRequest,
    TuneRequest,
    TuningJob,
    Workers,
    check_design_request,
    check_request,
)
from deadtime.app.limits import Limits
from deadtime.app.loop import FieldError, evaluate, page_loop, starting_gains, structure_info
from deadtime.cost.loop import Loop
from deadtime.errors import DeadtimeError
from deadtime.files import json_text

Message = dict[str, object]


class Session:
    """One tab: its last valid loop, its last tuning result and its running job."""

    def __init__(self) -> None:
        self.id = secrets.token_urlsafe(12)
        self.loop: Loop | None = None
        self.page: object = None
        self.tuned: Message | None = None
        self.design: Message | None = None
        self.job: TuningJob | None = None


@dataclass
class AppState:
    """What one server holds: its access rules, limits, sessions and processes."""

    access: Access
    limits: Limits
    sessions: dict[str, Session] = field(default_factory=dict)
    workers: Workers = field(init=False)

    def __post_init__(self) -> None:
        self.workers = Workers(self.limits.max_tuning, 60.0 * self.limits.idle_minutes)


def invalid(exc: DeadtimeError, seq: object = None) -> Message:
    """The ``invalid`` message of an error (its page field, when it names one)."""
    where = exc.field if isinstance(exc, FieldError) else "page"
    return {"type": "invalid", "seq": seq, "field": where, "message": str(exc)}


def identified(text: str, model: str, initial: str = "steady") -> Message:
    """``deadtime identify`` on a CSV record's text (the ``identified`` message)."""
    from deadtime.identify import delay_range_hint, identify_record, load_csv

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "record.csv"
        path.write_text(text, encoding="utf-8")
        try:
            record = load_csv(path)
        except DeadtimeError as exc:
            raise FieldError("csv", str(exc).replace(str(path), "the file")) from None
    try:
        fit = identify_record(record, model or "auto", initial=initial)
    except DeadtimeError as exc:
        raise FieldError("csv", str(exc)) from None
    lo, hi = delay_range_hint(fit.theta_interval, fit.parameters["theta"])
    note = fit.doubt_note()
    return {"type": "identified", "plant": fit.expression,
            "summary": fit.summary() + (f"\nwarning: {note}." if note else ""),
            "delay_range": f"{lo:.4g}:{hi:.4g}"}


class Connection:
    """A tab's socket: receives its messages and answers them, one session's worth."""

    def __init__(self, ws: WebSocket, state: AppState) -> None:
        self.ws = ws
        self.state = state
        self.session = Session()
        self._lock = asyncio.Lock()
        self._pending: dict[str, Message] = {}
        self._wake = asyncio.Event()

    async def send(self, message: Message) -> None:
        async with self._lock:
            await self.ws.send_text(json_text(message))

    async def serve(self) -> None:
        """Accept the socket and answer it until it closes (or refuse it, saying why)."""
        from deadtime.optimize import optimizer_names

        await self.ws.accept()
        sessions, limits = self.state.sessions, self.state.limits
        if len(sessions) >= limits.max_sessions:
            n = len(sessions)
            why = (f"{n} tab{'s are' if n != 1 else ' is'} open, this app's limit (deadtime "
                   "app --max-sessions); close one and reload this page")
            LOG.warning("refused a session: %s", why)
            await self.ws.send_text(json.dumps({"type": "refused", "message": why}))
            await self.ws.close(code=1013, reason="too many sessions")
            return
        sessions[self.session.id] = self.session
        tasks = [asyncio.create_task(self._evaluator()), asyncio.create_task(self._watch_job())]
        await asyncio.to_thread(self.state.workers.warm)  # the next tuning starts at once
        await self.send({"type": "hello", "session": self.session.id,
                         "structures": structure_info(), "optimizers": list(optimizer_names()),
                         "limits": limits.page_limits()})
        try:
            while True:
                await self._receive()
        except WebSocketDisconnect:
            pass
        finally:
            sessions.pop(self.session.id, None)
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            if self.session.job is not None:
                await asyncio.to_thread(self.session.job.kill)

    async def _receive(self) -> None:
        text = await self.ws.receive_text()
        limit = self.state.limits.message_bytes
        if len(text) > limit:
            await self.send({"type": "invalid", "field": "page", "message":
                             f"a message of {len(text) / 1e6:.1f} MB is over this app's limit "
                             f"of {limit / 1e6:g} MB; nothing was done"})
            return
        try:
            message = json.loads(text)
            if not isinstance(message, dict) or not isinstance(message.get("type"), str):
                raise TypeError
        except (ValueError, TypeError):
            await self.send({"type": "invalid", "field": "page",
                             "message": "not a message this server understands"})
            return
        try:
            await self._dispatch(str(message["type"]), message)
        except Exception as exc:  # a bug: say so, and keep the session alive
            await self.send({"type": "invalid", "field": "page",
                             "message": f"internal error: {exc!r}"})

    async def _dispatch(self, kind: str, message: Message) -> None:
        handlers: dict[str, Callable[[Message], Awaitable[None]]] = {
            "evaluate": self._evaluate, "tune": self._tune, "cancel": self._cancel,
            "identify": self._identify, "design": self._design, "start": self._start}
        handler = handlers.get(kind)
        if handler is None:
            await self.send({"type": "invalid", "field": "page",
                             "message": f"unknown message type {kind!r}"})
            return
        await handler(message)

    # ------------------------------------------------------------------ messages
    async def _evaluate(self, message: Message) -> None:
        self._pending["evaluate"] = message  # the newest wins; the evaluator takes it
        self._wake.set()

    async def _evaluator(self) -> None:
        while True:
            await self._wake.wait()
            self._wake.clear()
            message = self._pending.pop("evaluate", None)
            if message is None:
                continue
            seq = message.get("seq")
            try:
                data = await asyncio.to_thread(self._evaluated, message.get("page"))
                await self.send({"type": "evaluated", "seq": seq, **data})
            except DeadtimeError as exc:
                await self.send(invalid(exc, seq))
            except Exception as exc:  # a bug: say so, and keep the session alive
                await self.send({"type": "invalid", "seq": seq, "field": "page",
                                 "message": f"internal error: {exc!r}"})

    def _evaluated(self, page: object) -> Message:
        loop = page_loop(page)
        data = evaluate(loop)
        self.session.loop, self.session.page = loop, page
        return data

    async def _tune(self, message: Message) -> None:
        await self._run(message, design=False)

    async def _design(self, message: Message) -> None:
        await self._run(message, design=True)

    async def _run(self, message: Message, *, design: bool) -> None:
        session, state = self.session, self.state
        if session.job is not None and not session.job.finished:
            await self.send({"type": "tune_error", "field": "tuning",
                             "message": "a tuning run or design is already going; cancel "
                                        "it first"})
            return
        try:
            if design:
                csv = message.get("csv")
                if isinstance(csv, str) and len(csv) > state.limits.upload_bytes:
                    raise FieldError("csv", f"the record is {len(csv) / 1e6:.1f} MB; this "
                                     f"app designs from records up to "
                                     f"{state.limits.max_upload_mb:g} MB (deadtime design)")
                request: TuneRequest | DesignRequest = check_design_request(message)
            else:
                request = check_request(message, state.limits.max_evaluations)
        except DeadtimeError as exc:
            await self.send({**invalid(exc), "type": "tune_error"})
            return
        job = await asyncio.to_thread(state.workers.start, request)
        if job is None:
            limit = state.limits.max_tuning
            await self.send({"type": "tune_error", "field": "tuning", "message":
                             f"{limit} tuning run{'s are' if limit > 1 else ' is'} going, this "
                             "app's limit (deadtime app --max-tuning); try again when one has "
                             "finished"})
            return
        session.job = job
        if isinstance(request, TuneRequest):
            await self.send({"type": "tuning", "total": request.iterations})
        else:
            await self.send({"type": "designing"})

    async def _watch_job(self) -> None:
        while True:
            await asyncio.sleep(0.1)
            job = self.session.job
            if job is None or job.finished:
                continue
            for kind, data in job.poll():
                if kind == "progress":
                    await self.send({"type": "progress", **data})
                elif kind == "done" and data.get("design"):
                    self.session.design = data
                    await self.send({"type": "designed", **{k: v for k, v in data.items()
                                                            if k not in ("report",
                                                                         "controller")}})
                elif kind == "done":
                    result = data["result"]
                    self.session.tuned = result if isinstance(result, dict) else None
                    await self.send({"type": "tuned", "gains": data["gains"], "F": data["F"],
                                     "message": data["message"]})
                elif kind == "cancelled":
                    await self.send({"type": "cancelled"})
                else:
                    await self.send({"type": "tune_error", **data})

    async def _cancel(self, message: Message) -> None:
        job = self.session.job
        if job is not None and not job.finished:
            job.cancel()

    async def _identify(self, message: Message) -> None:
        limits = self.state.limits
        csv = str(message.get("csv", ""))
        try:
            if len(csv) > limits.upload_bytes:
                raise FieldError("csv", f"the record is {len(csv) / 1e6:.1f} MB; this app "
                                 f"identifies records up to {limits.max_upload_mb:g} MB "
                                 "(deadtime app --max-upload-mb, or deadtime identify)")
            await self.send(await asyncio.to_thread(
                identified, csv, str(message.get("model", "auto")),
                str(message.get("initial", "steady"))))
        except DeadtimeError as exc:
            await self.send(invalid(exc))

    async def _start(self, message: Message) -> None:
        from deadtime.plant import get_plant

        page = message.get("page")
        page = page if isinstance(page, dict) else {}
        try:
            gains = starting_gains(get_plant(str(page.get("plant") or "G2")),
                                   str(page.get("structure")))
            await self.send({"type": "start", "gains": gains})
        except DeadtimeError as exc:
            where = "structure" if "structure" in str(exc) else "plant"
            await self.send(invalid(FieldError(where, str(exc))))
