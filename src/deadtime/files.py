"""Writing outputs atomically (a temporary file renamed into place, never half a file),
and the JSON and CSV edges, where typed values become text."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import secrets
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``path`` all at once: a new file beside it, renamed over it when complete.

    The file is created with mode 0o666 less the umask, like any file a program
    writes (``mkstemp`` would make it 0o600, unreadable to a web server or a team).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


def _cell(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if value is None:
        return ""
    return value


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]],
              columns: Sequence[str] | None = None) -> None:
    """Rows of dicts → CSV with a header; missing values are empty cells."""
    cols = list(columns) if columns else list(dict.fromkeys(k for r in rows for k in r))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(cols)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in cols])
    write_text_atomic(path, buffer.getvalue())


def jsonable(value: Any) -> Any:
    """Plain JSON values: NaN → None, ±inf → "inf"/"-inf", numpy scalars → Python ones."""
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return jsonable(value.item())
    return value


def json_text(data: Any, indent: int | None = None) -> str:
    """Strict JSON (no NaN or Infinity tokens) of ``jsonable(data)``."""
    return json.dumps(jsonable(data), indent=indent, allow_nan=False, ensure_ascii=False)


def write_json(path: Path, data: Any) -> None:
    write_text_atomic(path, json_text(data, indent=1) + "\n")
