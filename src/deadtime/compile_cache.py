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
"""

from __future__ import annotations

import os
from collections.abc import Callable, Generator, Mapping
from contextlib import contextmanager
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
