"""Write a spec mapping back as TOML that ``load_campaign`` reads to the same spec."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _key(name: str) -> str:
    return name if _BARE_KEY.fullmatch(name) else _string(name)


def _string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def value(v: Any) -> str:
    """A TOML value: bools, numbers (inf and nan included), strings, arrays, inline tables."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_key(k)} = {value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dump_campaign(mapping: Mapping[str, Any]) -> str:
    """``{"campaign": {...}}`` as TOML: scalars first, then the arrays of tables and subtables."""
    c = mapping["campaign"]
    lines = ["[campaign]"]
    lines += [f"{_key(k)} = {value(v)}" for k, v in c.items()
              if k not in ("optimizers", "scenarios", "objectives", "report")]
    for array in ("optimizers", "scenarios"):
        for table in c.get(array, ()):
            lines += ["", f"[[campaign.{array}]]"]
            lines += [f"{_key(k)} = {value(v)}" for k, v in table.items()]
    for name, table in c.get("objectives", {}).items():
        lines += ["", f"[campaign.objectives.{_key(name)}]"]
        lines += [f"{_key(k)} = {value(v)}" for k, v in table.items()]
    if "report" in c:
        lines += ["", "[campaign.report]"]
        lines += [f"{_key(k)} = {value(v)}" for k, v in c["report"].items()]
    return "\n".join(lines) + "\n"
