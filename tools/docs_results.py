"""Copy the runs' own summaries into the documentation, so that no result table there
is typed by hand.

    python tools/docs_results.py reproduce DIR    # a `deadtime reproduce --out DIR`
    python tools/docs_results.py benchmark DIR    # a `deadtime benchmark --out DIR`

Each run writes DIR/summary.md; this replaces the text between the markers
``<!-- results:KIND -->`` and ``<!-- /results:KIND -->`` in README.md and docs/*.md
(KIND: ``reproduce`` or ``benchmark-BATCH``, the batch read from DIR/results.json) with
it and says which files it changed. Nothing is written when a marker pair is
missing or broken in a file that names it.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def kind_of(command: str, out: Path) -> str:
    if command == "reproduce":
        return "reproduce"
    batch = json.loads((out / "results.json").read_text())["batch"]
    return f"benchmark-{Path(batch).stem}"


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("reproduce", "benchmark"):
        print(__doc__.strip().splitlines()[0], file=sys.stderr)
        print("usage: python tools/docs_results.py reproduce|benchmark DIR", file=sys.stderr)
        return 2
    out = Path(argv[1])
    summary = out / "summary.md"
    if not summary.is_file():
        print(f"{summary}: no such file (a run of this version writes it)", file=sys.stderr)
        return 2
    kind = kind_of(argv[0], out)
    text = summary.read_text().strip()
    begin, end = f"<!-- results:{kind} -->", f"<!-- /results:{kind} -->"
    block = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
    changed = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        source = page.read_text()
        if begin not in source:
            continue
        if source.count(begin) != 1 or source.count(end) != 1:
            print(f"{page}: the markers {begin} … {end} must appear once each", file=sys.stderr)
            return 2
        new = block.sub(lambda _: f"{begin}\n{text}\n{end}", source)
        if new != source:
            page.write_text(new)
            changed.append(page.relative_to(ROOT))
    print(f"{kind}: " + (", ".join(map(str, changed)) if changed else "nothing changed"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
