"""The README's ROS 2 graph tables (vortex_msgs_py/docs.py): generated from the contract and the
node list, and the README holds exactly what is generated."""
import re

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from conftest import REPO
from vortex_msgs_py import contract as C
from vortex_msgs_py import docs
from vortex_msgs_py.graph import NODES

README = REPO / "README.md"


def cells(line):
    """The cells of a Markdown table row (pipes escaped as \\| stay inside their cell)."""
    assert line.startswith("| ") and line.endswith(" |"), line
    return [c.replace("\\|", "|") for c in re.split(r"(?<!\\) \| ", line[2:-2])]


def rows(table):
    lines = table.splitlines()
    header = cells(lines[0])
    assert lines[1] == "|" + "---|" * len(header)
    body = [cells(line) for line in lines[2:]]
    assert all(len(r) == len(header) for r in body), "a cell broke the table"
    return header, body


def test_readme_regions_are_the_generated_tables():
    regions = docs.readme_regions(README.read_text())
    assert regions["topic-table"] == docs.topic_table(), \
        "README topic table is stale: run `python -m vortex_msgs_py.docs --update-readme`"
    assert regions["node-table"] == docs.node_table(), \
        "README node table is stale: run `python -m vortex_msgs_py.docs --update-readme`"


def test_readme_section_names_every_topic_and_node():
    text = README.read_text()
    start = text.index("## ROS 2 graph\n")
    section = text[start:text.index("\n## ", start + 1)]
    assert "<!-- topic-table:start -->" in section and "<!-- node-table:end -->" in section
    for t in C.TOPICS:
        assert f"`{t.name}`" in section and t.type_name in section, t.name
    for n in NODES:
        assert f"| {n.name} | `{n.executable}` |" in section, n.name
    # the section comes after the usage part and before the benchmarks
    assert text.index("## Building on the robot") < start < text.index("## Benchmarks")


def test_topic_table_rows_follow_the_contract():
    header, body = rows(docs.topic_table())
    assert header == ["topic", "type", "QoS", "rate", "frame", "units", "publisher",
                      "subscribers", "content"]
    assert [r[0] for r in body] == [f"`{t.name}`" for t in C.TOPICS]
    for r, t in zip(body, C.TOPICS):
        row = dict(zip(header, r))
        assert row["type"] == f"`{t.type_name}`"
        assert row["publisher"] == t.publisher
        assert row["subscribers"].split(", ") == list(t.subscribers)
        assert (row["rate"], row["frame"], row["units"], row["content"]) == \
            (t.rate, t.frame, t.units, t.content)
        assert ("latched" in row["QoS"]) == t.is_state


def test_node_table_rows_follow_the_node_list():
    header, body = rows(docs.node_table())
    assert header == ["node", "executable", "runs on robot", "job"]
    assert [(r[0], r[1], r[2]) for r in body] == [
        (n.name, f"`{n.executable}`", "yes" if n.robot else "no (SIL only)") for n in NODES]
    assert dict((r[0], r[2]) for r in body)["simulator"] == "no (SIL only)"


@pytest.mark.parametrize("qos, text", [
    (C.QOS_STREAM, "reliable, volatile, depth 1000"),
    (C.QOS_STATE, "reliable, transient local (latched), depth 1"),
    (QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.VOLATILE), "best effort, volatile, keep all"),
])
def test_qos_text(qos, text):
    assert docs.qos_text(qos) == text


def test_pipes_in_a_cell_are_escaped():
    assert docs._row(["a|b", "c\n d"]) == "| a\\|b | c d |"
    assert cells(docs._row(["a|b", "c"])) == ["a|b", "c"]


def test_update_readme_rewrites_only_the_regions(tmp_path, capsys):
    readme = tmp_path / "README.md"
    before = ("# title\n\ntext\n\n<!-- topic-table:start -->\nSTALE ROW\n"
              "<!-- topic-table:end -->\nmiddle\n<!-- node-table:start -->\n"
              "<!-- node-table:end -->\nend\n")
    readme.write_text(before)
    assert docs.main(["--update-readme", "--readme", str(readme)]) == 0
    after = readme.read_text()
    assert after.startswith("# title\n\ntext\n\n<!-- topic-table:start -->\n| topic |")
    assert "\nmiddle\n" in after and after.endswith("<!-- node-table:end -->\nend\n")
    assert "STALE ROW" not in after
    assert docs.readme_regions(after) == {"topic-table": docs.topic_table(),
                                          "node-table": docs.node_table()}
    assert docs.update_readme(after) == after                       # idempotent
    capsys.readouterr()
    assert docs.main(["--update-readme", "--readme", str(readme)]) == 0
    assert "up to date" in capsys.readouterr().out


def test_update_readme_refuses_missing_markers(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("<!-- topic-table:start -->\n<!-- topic-table:end -->\n")
    assert docs.main(["--update-readme", "--readme", str(readme)]) == 2
    assert "node-table" in capsys.readouterr().err
    assert readme.read_text() == "<!-- topic-table:start -->\n<!-- topic-table:end -->\n"


def test_main_prints_both_tables(capsys):
    assert docs.main([]) == 0
    out = capsys.readouterr().out
    assert docs.topic_table() in out and docs.node_table() in out
