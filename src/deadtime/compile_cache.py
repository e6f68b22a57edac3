"""numba's disk cache shared by processes that compile at the same time.

A campaign's workers, and ``tune`` with its warmer (``deadtime.warm``), compile
different specializations of one kernel side by side into one cache directory.
numba saves a compiled specialization by reading the kernel's index file, choosing
the first free data-file number, writing the index and then the data
(``numba.core.caching.IndexDataCacheFile.save``), with no lock: two processes that
save at once both read the same index, both choose number 1, and the index written
last keeps one of the two entries — pointing, when the other process's data was
written last, at *that* specialization's code. The next process would then run one
specialization's machine code for another's constants.

``serialize_saves`` wraps the save of every cached kernel of a module in an
exclusive lock on a file beside the kernel's index (``fcntl.flock``; where that is
missing, as on Windows, saves stay as numba does them). A save then reads the index
as the previous save left it. Loading needs no lock: numba writes each file under a
temporary name and renames it into place.

``compiling`` lets a process use a specialization a warmer is compiling for it: the
warmer claims each specialization before compiling it (a file naming its pid), and
a process that needs one under a live claim waits for the claim to go (at most
``CLAIM_WAIT_SECONDS``), then loads it from the cache instead of compiling it too.

``UntilCached`` calls a small kernel's own Python while numba's cache has none of it
(a fresh machine): an optimizer's move kernel compiles in ~0.7 s, longer than a
tuning's few thousand moves take interpreted.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
import time
from collections.abc import Callable, Generator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]


@contextmanager
def _locked(path: str) -> Generator[None, None, None]:
    try:
        handle = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:  # an unwritable cache directory: numba's save will say so
        yield
        return
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        os.close(handle)  # releases the lock


def _serialized(save: Callable[[Any, Any], None], lock: str) -> Callable[[Any, Any], None]:
    def save_under_lock(key: Any, data: Any) -> None:
        with _locked(lock):
            save(key, data)
    return save_under_lock


def cache_index(dispatcher: Any) -> str | None:
    """The path of a cached numba kernel's index file in the disk cache (None: not a
    cached kernel); the file exists once some specialization of it is saved."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    index = getattr(cache_file, "_index_path", None)
    return None if index is None else str(index)


def serialize_saves(namespace: Mapping[str, Any]) -> None:
    """Serialize, across processes, the cache saves of every cached numba kernel in
    ``namespace`` (a module's ``globals()``)."""
    if fcntl is None:
        return
    for value in namespace.values():
        cache_file: Any = getattr(getattr(value, "_cache", None), "_cache_file", None)
        index = getattr(cache_file, "_index_path", None)
        if index is None or getattr(cache_file.save, "serialized", False):
            continue
        cache_file.save = _serialized(cache_file.save, index + ".lock")
        cache_file.save.serialized = True


class UntilCached:
    """A cached numba kernel of scalar float code, called as its Python source
    (``py_func``) until this process has it compiled, numba's disk cache holds it, or
    ``INTERPRETED_CALLS`` calls have been interpreted; then compiled (or loaded).

    For kernels whose Python gives the compiled kernel's bits: IEEE double
    arithmetic, ``abs``, ``min`` and ``max`` of finite values, in the written order
    (numba compiles them without fast-math); each such kernel has a test comparing
    both. A warmer (``WARMER_ENV`` set) always compiles.
    """

    INTERPRETED_CALLS = 20_000  # ~0.1 s of a move kernel interpreted

    def __init__(self, dispatcher: Any) -> None:
        self.dispatcher = dispatcher
        self._interpreted = 0
        self._ready = bool(os.environ.get(WARMER_ENV))
        functools.update_wrapper(self, dispatcher.py_func)

    def _cached(self) -> bool:
        index = cache_index(self.dispatcher)
        return index is None or bool(self.dispatcher.signatures) or os.path.exists(index)

    def use_compiled(self) -> None:
        """Compile (or load) on the next call, whatever the cache holds."""
        self._ready = True

    def __call__(self, *args: Any) -> Any:
        if not self._ready:
            self._interpreted += 1
            if self._interpreted <= self.INTERPRETED_CALLS and not self._cached():
                return self.dispatcher.py_func(*args)
            self._ready = True
        return self.dispatcher(*args)


CLAIM_WAIT_SECONDS = 30.0  # a claimant slower than this is compiled beside, not awaited
WARMER_ENV = "DEADTIME_WARM_LOCK"  # set in a warmer's environment (deadtime.warm)


def _claim_path(dispatcher: Any, signature: Any) -> Path:
    where = str(getattr(getattr(dispatcher, "_cache", None), "_cache_path", ""))
    tag = hashlib.sha1(f"{where}\0{signature!r}".encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"deadtime-compiling-{tag}"


def _claimant(path: Path) -> int | None:
    """The pid of the live process that claims ``path``, if any."""
    try:
        pid = int(path.read_text())
    except (OSError, ValueError):
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except OSError:  # alive, another user's
        pass
    return pid


@contextmanager
def compiling(dispatcher: Any, signature: Any) -> Generator[None, None, None]:
    """Around compiling (or loading) one specialization of a cached kernel: a warmer
    claims it meanwhile; another process first waits out a warmer's live claim."""
    path = _claim_path(dispatcher, signature)
    if os.environ.get(WARMER_ENV):
        temporary = path.with_name(f"{path.name}.{os.getpid()}")
        try:
            temporary.write_text(str(os.getpid()))
            os.replace(temporary, path)
        except OSError:
            pass
        try:
            yield
        finally:
            path.unlink(missing_ok=True)
        return
    deadline = time.monotonic() + CLAIM_WAIT_SECONDS
    while _claimant(path) not in (None, os.getpid()) and time.monotonic() < deadline:
        time.sleep(0.05)
    yield
