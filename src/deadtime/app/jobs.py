"""A tuning run (or a design from a record) of one page, in its own process.

The kernel holds the GIL, so a tuning run in a thread would stall every other
tab's redraws; a process does not, and it can be stopped whatever it is doing.
Progress comes back through a queue after every iteration; cancelling sets an
event the optimizer's callback checks (a clean stop at the next iteration), and a
process that does not stop within ``GRACE`` seconds is terminated. The process
is started with ``spawn`` (never ``fork``: the server runs threads and an event
loop, and numba does not survive a fork safely).
"""

from __future__ import annotations

import atexit
import contextlib
import math
import multiprocessing as mp
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from multiprocessing.queues import Queue
    from multiprocessing.synchronize import Event

    from deadtime.cost.loop import Loop
    from deadtime.optimize import IterationInfo

Message = dict[str, object]

#: Seconds a cancelled run gets to stop by itself before it is terminated.
GRACE = 3.0


@dataclass(frozen=True)
class TuneRequest:
    """What the page asks for: its loop, an optimizer and a budget, and robustness."""

    page: dict[str, object]
    optimizer: str = "hbo"
    iterations: int = 30
    pop_size: int = 25
    seed: int = 0
    delay_range: str = ""


@dataclass(frozen=True)
class DesignRequest:
    """``deadtime design`` on a CSV record's text: the model family, whether the record
    starts in a transient, the Ms target."""

    csv: str
    model: str = "auto"
    initial: str = "steady"
    ms: float = 1.6


def check_design_request(data: Mapping[str, object]) -> DesignRequest:
    """The page's design fields, checked (``FieldError`` names a bad one)."""
    from deadtime.app.loop import FieldError
    from deadtime.identify import MODEL_NAMES

    model = str(data.get("model") or "auto")
    if model not in MODEL_NAMES:
        raise FieldError("csv", f"unknown model {model!r}; choose one of "
                                f"{', '.join(MODEL_NAMES)}")
    initial = str(data.get("initial") or "steady")
    if initial not in ("steady", "estimate"):
        raise FieldError("csv", f"initial must be steady or estimate, got {initial!r}")
    raw = data.get("ms", 1.6)
    try:
        ms = float(raw) if isinstance(raw, int | float | str) and not isinstance(raw, bool) \
            else math.nan
    except ValueError:
        ms = math.nan
    if not (math.isfinite(ms) and ms > 1.0):
        raise FieldError("design_ms", f"the Ms target must be a number > 1, got {raw!r}")
    csv = data.get("csv")
    if not isinstance(csv, str) or not csv.strip():
        raise FieldError("csv", "choose a CSV file first")
    return DesignRequest(csv, model, initial, ms)


def run_design(request: DesignRequest) -> Message:
    """``deadtime design`` on the record, as the command runs it (in this process; the
    price-of-robustness figure's other Ms targets left out, which moves nothing at
    the target): what the page shows, the report and the pick's controller.json."""
    import json
    import tempfile
    from pathlib import Path

    from deadtime.app.loop import FieldError
    from deadtime.design import DesignSettings, design_fit
    from deadtime.errors import DeadtimeError
    from deadtime.identify import identify_record, load_csv
    from deadtime.report.design import write_design_report

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "record.csv"
        path.write_text(request.csv, encoding="utf-8")
        try:
            fit = identify_record(load_csv(path), request.model, initial=request.initial)
            result = design_fit(fit, DesignSettings(ms=request.ms, price_ms=()),
                                source="the record")
        except DeadtimeError as exc:
            raise FieldError("csv", str(exc).replace(str(path), "the file")) from None
        out = Path(folder) / "design"
        page = write_design_report(result, out)
        report = page.read_text(encoding="utf-8")
        controller = out / "controller.json"
        content = json.loads(controller.read_text()) if controller.exists() else None
    lo, hi = result.delay_range
    rows = [{"structure": c.label, "qualifies": c.qualifies,
             "worst": c.spread.worst if c.spread else None,
             "ms_worst": c.spread.ms_worst if c.spread else None,
             "interval": list(c.tuned.interval) if c.tuned.interval else None,
             "why_not": "; ".join(c.reasons)} for c in result.order]
    return {"design": True, "plant": fit.expression, "delay_range": f"{lo:.4g}:{hi:.4g}",
            "summary": fit.summary(), "words": result.words,
            "pick": result.pick.label if result.pick is not None else None, "rows": rows,
            "use": None if content is None else _page_fields(content),
            "report": report, "controller": content}


def _page_fields(controller: Mapping[str, object]) -> Message:
    """The pick (controller.json's content) as the page's controller fields."""

    def poly(p: object) -> str:
        assert isinstance(p, list)
        n = len(p) - 1
        return "(" + " + ".join(f"{c!r}*s^{n - k}" if n > k else f"{c!r}"
                                for k, c in enumerate(p)) + ")"

    fr = controller.get("fr")
    return {"structure": controller["structure"], "derivative": controller["derivative"],
            "filter_n": controller["filter_n"], "model": controller.get("model") or "",
            "fr": "" if not isinstance(fr, Mapping) else f"{poly(fr['num'])}/{poly(fr['den'])}",
            "gains": controller["gains"]}


def check_request(data: Mapping[str, object],
                  max_evaluations: int | None = None) -> TuneRequest:
    """The page's tuning fields, checked (``FieldError`` names a bad one); a budget of
    more than ``max_evaluations`` (iterations × population) is refused."""
    from deadtime.app.loop import FieldError, page_loop
    from deadtime.optimize import optimizer_names
    from deadtime.spec import SpecError
    from deadtime.spec.values import is_blank, whole

    loop = page_loop(data.get("page"))
    name = str(data.get("optimizer", "hbo"))
    if name not in optimizer_names():
        raise FieldError("optimizer", f"unknown optimizer {name!r}")
    defaults = {"iterations": 30, "pop_size": 25, "seed": 0}
    values: dict[str, int] = {}
    for key, low, high in (("iterations", 1, 2000), ("pop_size", 4, 500), ("seed", 0, 2**31)):
        raw = data.get(key)
        try:
            values[key] = defaults[key] if is_blank(raw) else whole(raw, key, low, high)
        except SpecError as exc:
            raise FieldError(key, f"{key} {exc.detail}") from None
    budget = values["iterations"] * values["pop_size"]
    if max_evaluations is not None and budget > max_evaluations:
        raise FieldError("iterations", f"{values['iterations']} iterations × population "
                         f"{values['pop_size']} = {budget} evaluations exceed this app's "
                         f"limit of {max_evaluations} (deadtime app --max-evaluations)")
    page = data.get("page")
    assert isinstance(page, Mapping)  # page_loop has checked it
    request = TuneRequest(page=dict(page), optimizer=name,
                          delay_range=str(data.get("delay_range") or "").strip(), **values)
    _tuned_loop(request, loop)  # a bad range is named now, not in the process
    return request


def _tuned_loop(request: TuneRequest, loop: Loop | None = None) -> Loop:
    """The page's loop with the request's delay range as its objective's."""
    from dataclasses import replace

    from deadtime.app.loop import page_loop, parse_delay_range

    loop = loop or page_loop(request.page)
    objective = replace(loop.objective, delay_range=parse_delay_range(request.delay_range))
    return replace(loop, objective=objective)


def run_tuning(request: TuneRequest, progress: Callable[[Message], object] | None = None,
               stop: Callable[[], bool] | None = None) -> Message:
    """Tune as ``deadtime tune`` does; returns the gains, F and result.json's content."""
    from deadtime.optimize import make_optimizer
    from deadtime.report.tune import tune_result_content
    from deadtime.tuning import tune

    loop = _tuned_loop(request)
    optimizer = make_optimizer(request.optimizer, pop_size=request.pop_size)

    def callback(info: IterationInfo) -> bool:
        if progress is not None:
            progress({"nit": info.nit, "nfev": info.nfev, "best": float(info.fun),
                      "total": request.iterations})
        return bool(stop is not None and stop())

    result = tune(loop.plant, loop.structure, optimizer, scenario=loop.scenario,
                  objective=loop.objective, max_iter=request.iterations, seed=request.seed,
                  callback=callback)
    tuned = result.loop
    content = tune_result_content(result, margins=tuned.margins(), runs=tuned.cases())
    return {"gains": result.gains, "F": result.fun, "result": content,
            "message": result.optimization.message}


def _worker(request: TuneRequest | DesignRequest, out: Queue[tuple[str, Message]],
            cancel: Event) -> None:
    from deadtime.app.loop import FieldError
    from deadtime.errors import DeadtimeError

    try:
        if isinstance(request, DesignRequest):
            done = run_design(request)
        else:
            done = run_tuning(request, progress=lambda p: out.put(("progress", p)),
                              stop=cancel.is_set)
        out.put(("cancelled", {}) if cancel.is_set() else ("done", done))
    except FieldError as exc:
        out.put(("error", {"field": exc.field, "message": str(exc)}))
    except DeadtimeError as exc:
        out.put(("error", {"field": "tuning", "message": str(exc)}))
    except Exception as exc:  # a bug: say so on the page rather than hang it
        out.put(("error", {"field": "tuning", "message": f"internal error: {exc!r}"}))


def _standby(inbox: Queue[TuneRequest | DesignRequest | None],
             out: Queue[tuple[str, Message]], cancel: Event) -> None:
    """Import and warm up, then wait for the one request this process will run."""
    from deadtime.app.loop import evaluate, page_loop, starting_gains
    from deadtime.plant import get_plant
    from deadtime.report import tune as _report  # noqa: F401  (result.json's code)

    try:  # load the default loop's compiled kernels from numba's cache
        evaluate(page_loop({"plant": "G2", "structure": "msp-pipd", "gains":
                            starting_gains(get_plant("G2"), "msp-pipd")}))
    except Exception:  # a warm-up only; the run reports its own errors
        pass
    request = inbox.get()
    if request is not None:
        _worker(request, out, cancel)


# Standby processes started and still alive, held here so that their queues outlive
# whoever dropped them: at exit they are stopped before multiprocessing removes the
# named semaphores of their queues, which a child still starting up would otherwise
# fail to open (a harmless but noisy traceback).
_STARTED: set[Standby] = set()


@atexit.register
def _stop_standbys() -> None:
    for standby in list(_STARTED):
        with contextlib.suppress(Exception):
            standby.close()


class Standby:
    """A spawned process that has already imported the project and waits for a request,
    so that a tuning starts at once instead of after the imports."""

    def __init__(self) -> None:
        context = mp.get_context("spawn")
        self.inbox = context.Queue()
        self.out = context.Queue()
        self.cancel = context.Event()
        self.process = context.Process(target=_standby, args=(self.inbox, self.out,
                                                              self.cancel), daemon=True)
        self.process.start()
        for ended in [p for p in _STARTED if not p.process.is_alive()]:
            _STARTED.discard(ended)
        _STARTED.add(self)

    def close(self) -> None:
        """Stop the waiting process (it holds nothing: terminating it loses nothing)."""
        if self.process.is_alive():
            self.process.terminate()
        self.process.join(timeout=GRACE)


class TuningJob:
    """One tuning run (or design) in its own process (a ``Standby`` when given one);
    ``poll`` drains its messages."""

    def __init__(self, request: TuneRequest | DesignRequest,
                 standby: Standby | None = None) -> None:
        if standby is None or not standby.process.is_alive():
            standby = Standby()
        # Hold the whole standby: its queues' semaphores are named, and a child still
        # starting up cannot open them once the parent's objects are collected.
        self._standby = standby
        self._queue = standby.out
        self._cancel = standby.cancel
        self._process = standby.process
        standby.inbox.put(request)
        self.finished = False
        self._cancelled_at = math.inf

    def poll(self) -> list[tuple[str, Message]]:
        """Messages since the last poll: ("progress" | "done" | "error" | "cancelled", data)."""
        messages = []
        while True:
            try:
                messages.append(self._queue.get_nowait())
            except queue.Empty:
                break
        if any(kind != "progress" for kind, _ in messages):
            self.finished = True
            self._process.join(timeout=GRACE)
        elif not self._process.is_alive() and not self.finished:
            self.finished = True
            messages.append(("cancelled", {}) if self._cancel.is_set() else (
                "error", {"field": "tuning", "message": "the tuning process ended "
                          f"unexpectedly (exit code {self._process.exitcode})"}))
        elif time.monotonic() - self._cancelled_at > GRACE and self._process.is_alive():
            self._process.terminate()
        return messages

    def cancel(self) -> None:
        """Ask the run to stop; it is terminated if it has not after ``GRACE`` seconds."""
        self._cancel.set()
        self._cancelled_at = min(self._cancelled_at, time.monotonic())

    def alive(self) -> bool:
        """Whether its process still runs (it counts against the server's limit)."""
        return bool(self._process.is_alive())

    def kill(self) -> None:
        """Stop now (the page is gone)."""
        self._cancel.set()
        if self._process.is_alive():
            self._process.join(timeout=0.5)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=GRACE)
        self.finished = True


class Workers:
    """The server's tuning processes: at most ``limit`` alive at once, one kept warm.

    Every tab used to keep a warm process of its own (about 250 MB each, so a page
    opening 30 sockets started 30); now the server keeps one, hands it to the next
    tuning and warms the next one while fewer than ``limit`` run. A warm process
    unused for ``idle_seconds`` is stopped (``reap``) and made again on demand.
    Thread-safe: the server calls it from its event loop and from worker threads.
    """

    def __init__(self, limit: int, idle_seconds: float) -> None:
        self.limit = limit
        self.idle_seconds = idle_seconds
        self._lock = threading.Lock()
        self._warm: Standby | None = None
        self._warm_since = 0.0
        self._jobs: list[TuningJob] = []

    def _running(self) -> int:
        self._jobs = [job for job in self._jobs if job.alive()]
        return len(self._jobs)

    @property
    def alive(self) -> int:
        """Processes alive now: running tunings and the warm one."""
        with self._lock:
            return self._running() + int(self._warm is not None
                                         and self._warm.process.is_alive())

    def warm(self) -> None:
        """Make the warm process if there is none and the limit leaves room for it."""
        with self._lock:
            if self._warm is not None and not self._warm.process.is_alive():
                self._warm = None
            if self._warm is None and self._running() < self.limit:
                self._warm = Standby()
            self._warm_since = time.monotonic()

    def start(self, request: TuneRequest | DesignRequest) -> TuningJob | None:
        """Run ``request`` in the warm process (or a new one); None when ``limit``
        tunings are running already."""
        with self._lock:
            if self._running() >= self.limit:
                return None
            standby, self._warm = self._warm, None
            job = TuningJob(request, standby)
            self._jobs.append(job)
        self.warm()
        return job

    def reap(self) -> None:
        """Stop the warm process if it has waited longer than ``idle_seconds``."""
        with self._lock:
            if self._warm is None or time.monotonic() - self._warm_since < self.idle_seconds:
                return
            standby, self._warm = self._warm, None
        standby.close()

    def close(self) -> None:
        """Stop every process (the server is shutting down)."""
        with self._lock:
            standby, self._warm = self._warm, None
            jobs, self._jobs = self._jobs, []
        if standby is not None:
            standby.close()
        for job in jobs:
            job.kill()
