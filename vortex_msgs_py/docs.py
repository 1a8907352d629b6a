"""The generated tables of docs/: the graph's nodes and topics (docs/topics.md, from the node list
and the topic contract) and every node's declared parameters (docs/parameters.md)."""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile

from .contract import TOPICS
from .graph import NODES
from .parameters import Param

PROG = "python -m vortex_msgs_py.docs"
DOCS_DIR = Path(__file__).resolve().parent.parent / "docs"
#: The generated regions of each docs file (file name in docs/ -> region names).
FILES: dict[str, tuple[str, ...]] = {
    "topics.md": ("node-table", "topic-table"),
    "parameters.md": ("parameter-tables",),
}


def _cell(text: str) -> str:
    """A Markdown table cell: one line, pipes escaped."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = [_row(header), "|" + "---|" * len(header)]
    lines += [_row(r) for r in rows]
    return "\n".join(lines)


def qos_text(qos: QoSProfile) -> str:
    """Compact QoS, e.g. "reliable, volatile, depth 1000"."""
    reliability = qos.reliability.name.lower().replace("_", " ")
    durability = qos.durability.name.lower().replace("_", " ")
    if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        durability += " (latched)"
    history = "keep all" if qos.history == HistoryPolicy.KEEP_ALL else f"depth {qos.depth}"
    return f"{reliability}, {durability}, {history}"


def topic_table() -> str:
    """Markdown table of the contract, one row per topic in :data:`TOPICS` order."""
    header = ("topic", "type", "QoS", "rate", "frame", "units", "publisher", "subscribers",
              "content")
    rows = [(f"`{t.name}`", f"`{t.type_name}`", qos_text(t.qos), t.rate, t.frame, t.units,
             t.publisher, ", ".join(t.subscribers), t.content) for t in TOPICS]
    return _table(header, rows)


def node_table() -> str:
    """Markdown table of the node list, in start order."""
    header = ("node", "executable", "runs on robot", "job")
    rows = [(n.name, f"`{n.executable}`", "yes" if n.robot else "no (SIL only)", n.job)
            for n in NODES]
    return _table(header, rows)


def _value_text(value: object) -> str:
    """A default as a params file writes it (``1.0`` for a float: rclpy refuses ``1``)."""
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, list) and len(value) > 8:
        return f"{len(value)} values"
    if isinstance(value, list):
        return "`[" + ", ".join(repr(v) for v in value) + "]`"
    return f"`{value!r}`"


def _range_text(prm: Param) -> str:
    if prm.choices:
        return ", ".join(prm.choices)
    parts = []
    if prm.length is not None:
        parts.append(f"{prm.length} elements")
    if prm.low is not None or prm.high is not None:
        lo = "-inf" if prm.low is None else f"{prm.low:g}"
        hi = "inf" if prm.high is None else f"{prm.high:g}"
        parts.append(f"[{lo}, {hi}]")
    return "; ".join(parts) or "-"


def parameter_table(params: Sequence[Param]) -> str:
    """Markdown table of a node's declared parameters, in declaration order."""
    header = ("parameter", "default", "range", "at run time", "description")
    rows = [(f"`{p.name}`", _value_text(p.default), _range_text(p),
             "tunable" if p.tunable else "read-only", p.description) for p in params]
    return _table(header, rows)


def parameter_tables() -> str:
    """One parameter table per node of the graph, in start order, under a heading each."""
    parts = []
    for n in NODES:
        params = n.node_class().PARAMS
        body = parameter_table(params) if params else "No parameters of its own."
        parts.append(f"### {n.name} (`{n.executable}`)\n\n{body}")
    return "\n\n".join(parts)


def _generated(region: str) -> str:
    return {"topic-table": topic_table, "node-table": node_table,
            "parameter-tables": parameter_tables}[region]()


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- {name}:start -->\n)(.*?)(<!-- {name}:end -->)", re.S)


def regions(text: str, names: Sequence[str]) -> dict[str, str]:
    """The content of each marked region ``names`` of a docs file; ValueError if a marker pair
    is missing or appears more than once."""
    out = {}
    for name in names:
        found = _pattern(name).findall(text)
        if len(found) != 1:
            raise ValueError(f"expected one '<!-- {name}:start -->' ... "
                             f"'<!-- {name}:end -->' region, found {len(found)}")
        out[name] = found[0][1].removesuffix("\n")
    return out


def update_regions(text: str, names: Sequence[str]) -> str:
    """``text`` with each marked region of ``names`` replaced by the generated table."""
    regions(text, names)                        # refuses missing or repeated markers
    for name in names:
        table = _generated(name)
        text = _pattern(name).sub(lambda m: m.group(1) + table + "\n" + m.group(3), text)
    return text


def main(argv: Sequence[str] | None = None) -> int:
    """Print the tables, or with ``--update`` rewrite the marked regions of the docs files."""
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__)
    ap.add_argument("--update", "--update-readme", dest="update", action="store_true",
                    help="rewrite the generated regions of " + ", ".join(
                        f"docs/{f}" for f in FILES) + " instead of printing "
                    "(--update-readme: the old name)")
    ap.add_argument("--docs-dir", type=Path, default=DOCS_DIR, help=f"(default: {DOCS_DIR})")
    a = ap.parse_args(argv)
    if not a.update:
        print(node_table(), topic_table(), parameter_tables(), sep="\n\n")
        return 0
    texts = {}                                  # every file checked before any is written
    for name, names in FILES.items():
        path = a.docs_dir / name
        try:
            old = path.read_text()
            texts[path] = (old, update_regions(old, names))
        except (OSError, ValueError) as exc:
            print(f"{PROG}: error: {path}: {exc}", file=sys.stderr)
            return 2
    for path, (old, new) in texts.items():
        if new != old:
            path.write_text(new)
            print(f"updated {path}")
        else:
            print(f"{path} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
