"""The C mirror of the Python core as data: ``native/mirror.toml`` and the tables written from it.

Each ``[[function]]`` of the manifest names a C function (``"native/src/sp_errors.c:sp_steps_of"``), the
Python it mirrors (dotted names; none for the allocator and the releases, with a ``note``) and the tests that
pin the two together (``"tests/test_native_core.py::test_design_equals_python"``); each ``[[limit]]`` a C
constant and the Python constant it equals. ``tests/test_c_mirror.py`` checks the manifest against the sources
and the tests. The table of ``native/src/sp_core.h`` and the one in ``docs/architecture.md`` are written from
it, between their markers::

    python native/mirror.py          # rewrite both tables
    python native/mirror.py --check  # exit 1 if either differs
"""

import sys
import textwrap
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MANIFEST = HERE / "mirror.toml"
CORE_HEADER = HERE / "src" / "sp_core.h"
ARCHITECTURE = ROOT / "docs" / "architecture.md"

CORE_BEGIN = " * <mirror table, written from native/mirror.toml by python native/mirror.py>\n"
CORE_END = " * </mirror table>\n"
DOCS_BEGIN = "<!-- mirror table, written from native/mirror.toml by python native/mirror.py -->\n"
DOCS_END = "<!-- end of the mirror table -->\n"
PACKAGE = "suspension_preview."


def load(path=MANIFEST):
    """The manifest as ``{"function": [...], "limit": [...]}``."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    return {"function": data.get("function", []), "limit": data.get("limit", [])}


def split_c(entry):
    """``(file, name)`` of an entry's ``c`` field."""
    file, _, name = entry["c"].rpartition(":")
    return file, name


def _short(name):
    return name[len(PACKAGE):] if name.startswith(PACKAGE) else name


def _unique(items):
    return list(dict.fromkeys(items))


def by_file(manifest):
    """``[(C file, [Python names], [tests], [notes])]`` in manifest order, one row per C file."""
    rows = {}
    for entry in manifest["function"]:
        file, _ = split_c(entry)
        row = rows.setdefault(file, ([], [], []))
        row[0].extend(_short(p) for p in entry["python"])
        row[1].extend(entry["tests"])
        if not entry["python"]:
            row[2].append(entry["note"])
    return [(file, _unique(p), _unique(t), _unique(n)) for file, (p, t, n) in rows.items()]


def core_table(manifest):
    """The lines of sp_core.h's comment between its markers: each C file and what it mirrors."""
    lines = []
    for file, python, _, _ in by_file(manifest):
        stem = Path(file).stem
        if not file.startswith("native/src/"):
            continue
        text = ", ".join(python) if python else "(no Python counterpart)"
        body = textwrap.wrap(text, 96 - 17, break_on_hyphens=False)
        for i, part in enumerate(body):
            lines.append(" *   " + (stem if i == 0 else "").ljust(15) + part + "\n")
    return "".join(lines)


def _test_id(test):
    file, _, name = test.partition("::")
    return f"`{Path(file).name}::{name}`"


def docs_table(manifest):
    """The Markdown table of docs/architecture.md between its markers."""
    lines = ["| C file | mirrors | pinned by |\n", "| --- | --- | --- |\n"]
    for file, python, tests, notes in by_file(manifest):
        mirrors = ", ".join(f"`{p}`" for p in python)
        if notes and not python:
            mirrors = "; ".join(notes)
        lines.append(f"| `{file}` | {mirrors} | {', '.join(_test_id(t) for t in tests)} |\n")
    return "".join(lines)


def _replace(text, begin, end, body, path):
    if text.count(begin) != 1 or text.count(end) != 1:
        raise ValueError(f"{path}: the markers {begin.strip()!r} and {end.strip()!r} must appear once each")
    head, rest = text.split(begin)
    _, tail = rest.split(end)
    return head + begin + body + end + tail


def rendered(manifest=None):
    """``{path: text}`` of sp_core.h and docs/architecture.md with their tables written from the manifest."""
    manifest = load() if manifest is None else manifest
    core = CORE_HEADER.read_text()
    docs = ARCHITECTURE.read_text()
    return {CORE_HEADER: _replace(core, CORE_BEGIN, CORE_END, core_table(manifest), CORE_HEADER),
            ARCHITECTURE: _replace(docs, DOCS_BEGIN, DOCS_END, docs_table(manifest), ARCHITECTURE)}


def main(argv):
    stale = [path for path, text in rendered().items() if path.read_text() != text]
    if "--check" in argv:
        for path in stale:
            print(f"{path}: its mirror table differs from {MANIFEST}; run python native/mirror.py")
        return 1 if stale else 0
    for path, text in rendered().items():
        path.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
