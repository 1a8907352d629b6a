"""The README's ROS 2 graph tables, generated from the topic contract and the node list."""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile

from .contract import TOPICS
from .graph import NODES

PROG = "python -m vortex_msgs_py.docs"
README = Path(__file__).resolve().parent.parent / "README.md"
#: Marked regions of the README: name -> generator.
REGIONS = ("topic-table", "node-table")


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


def _generated() -> dict[str, str]:
    return {"topic-table": topic_table(), "node-table": node_table()}


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- {name}:start -->\n)(.*?)(<!-- {name}:end -->)", re.S)


def readme_regions(text: str) -> dict[str, str]:
    """The content of each marked region of a README; ValueError if a marker pair is missing or
    appears more than once."""
    out = {}
    for name in REGIONS:
        found = _pattern(name).findall(text)
        if len(found) != 1:
            raise ValueError(f"README: expected one '<!-- {name}:start -->' ... "
                             f"'<!-- {name}:end -->' region, found {len(found)}")
        out[name] = found[0][1].removesuffix("\n")
    return out


def update_readme(text: str) -> str:
    """``text`` with every marked region replaced by the generated table."""
    readme_regions(text)                        # refuses missing or repeated markers
    for name, table in _generated().items():
        text = _pattern(name).sub(lambda m: m.group(1) + table + "\n" + m.group(3), text)
    return text


def main(argv: Sequence[str] | None = None) -> int:
    """Print the tables, or with ``--update-readme`` rewrite the README's marked regions."""
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__)
    ap.add_argument("--update-readme", action="store_true",
                    help="rewrite the marked regions of the README instead of printing")
    ap.add_argument("--readme", type=Path, default=README, help=f"(default: {README})")
    a = ap.parse_args(argv)
    if not a.update_readme:
        print(topic_table(), node_table(), sep="\n\n")
        return 0
    try:
        old = a.readme.read_text()
        new = update_readme(old)
    except (OSError, ValueError) as exc:
        print(f"{PROG}: error: {a.readme}: {exc}", file=sys.stderr)
        return 2
    if new != old:
        a.readme.write_text(new)
        print(f"updated {a.readme}")
    else:
        print(f"{a.readme} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
