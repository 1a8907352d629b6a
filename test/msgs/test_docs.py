"""The generated tables of docs/ (vortex_msgs_py/docs.py): the graph's nodes and topics in
docs/topics.md and every node's parameters in docs/parameters.md hold exactly what is generated
from the node list, the contract and the nodes' parameter rows; and the README and docs/ link
only to files that exist."""
import ast
import re
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from conftest import REPO
from vortex_msgs_py import contract as C
from vortex_msgs_py import docs
from vortex_msgs_py.graph import NODES

README = REPO / "README.md"
TOPICS_MD = REPO / "docs" / "topics.md"
PARAMETERS_MD = REPO / "docs" / "parameters.md"
#: Every Markdown file a reader reaches from the front door.
MARKDOWN = [README, REPO / "bench" / "README.md", *sorted((REPO / "docs").glob("*.md"))]
STALE = "is stale: run `.venv/bin/python -m vortex_msgs_py.docs --update`"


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


def test_docs_regions_are_the_generated_tables():
    regions = docs.regions(TOPICS_MD.read_text(), docs.FILES["topics.md"])
    assert regions["topic-table"] == docs.topic_table(), f"docs/topics.md topic table {STALE}"
    assert regions["node-table"] == docs.node_table(), f"docs/topics.md node table {STALE}"
    regions = docs.regions(PARAMETERS_MD.read_text(), docs.FILES["parameters.md"])
    assert regions["parameter-tables"] == docs.parameter_tables(), \
        f"docs/parameters.md {STALE}"


def test_topics_doc_names_every_topic_and_node():
    text = TOPICS_MD.read_text()
    for t in C.TOPICS:
        assert f"`{t.name}`" in text and t.type_name in text, t.name
    for n in NODES:
        assert f"| {n.name} | `{n.executable}` |" in text, n.name


def test_parameters_doc_names_every_parameter_of_every_node():
    text = PARAMETERS_MD.read_text()
    for n in NODES:
        section = text.index(f"### {n.name} (`{n.executable}`)")
        end = text.find("\n### ", section + 1)
        body = text[section:end if end > 0 else len(text)]
        for prm in n.node_class().PARAMS:
            row = next((line for line in body.splitlines()
                        if line.startswith(f"| `{prm.name}` |")), None)
            assert row is not None, (n.name, prm.name)
            assert ("tunable" in row) == prm.tunable, (n.name, prm.name)


def test_parameter_table_defaults_are_written_as_a_params_file_takes_them():
    from vortex_msgs_py.parameters import Param
    table = docs.parameter_table([Param("a", 1.0, "x", low=0.0), Param("b", [1.0, 2.5], "y"),
                                  Param("c", "newest", "z", choices=("exact", "newest")),
                                  Param("d", True, "w"), Param("e", 3, "v", low=1, high=9)])
    header, body = rows(table)
    assert header == ["parameter", "default", "range", "at run time", "description"]
    assert [r[1] for r in body] == ["`1.0`", "`[1.0, 2.5]`", '`"newest"`', "`true`", "`3`"]
    assert [r[2] for r in body] == ["[0, inf]", "-", "exact, newest", "-", "[1, 9]"]


def _links(path: Path):
    """The relative link targets of a Markdown file (inline links and images), as (file,
    anchor); file "" is the file itself, anchor "" none."""
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)    # code blocks hold no links
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):
            continue                                                  # a URL
        file, _, anchor = target.partition("#")
        yield file, anchor


def _anchors(path: Path) -> set[str]:
    """The anchors of a Markdown file's headings, as GitHub makes them."""
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
            for h in re.findall(r"^#+ (.*)$", text, flags=re.M)}


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(path):
    missing = []
    for file, anchor in _links(path):
        target = path.parent / file if file else path
        if not target.exists():
            missing.append(file)
        elif anchor and target.suffix == ".md" and anchor not in _anchors(target):
            missing.append(f"{file}#{anchor}")
    assert not missing, f"{path.relative_to(REPO)} links to what does not exist: {missing}"


def test_links_are_found():
    assert ("docs/topics.md", "") in list(_links(README))
    assert ("docs/sil.md", "repeatability") in list(_links(README))
    assert "the-topics" not in _anchors(TOPICS_MD) and "topics" in _anchors(TOPICS_MD)
    assert "qos-of-every-topic-and-overriding-it" in _anchors(TOPICS_MD)


def _defined(path: Path) -> set[str]:
    """Every function, class, method (``Class.method``) and module-level name of a module."""
    names = set()
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            if isinstance(node, ast.ClassDef):
                names |= {f"{node.name}.{m.name}" for m in node.body
                          if isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef))}
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


THESIS_MD = REPO / "docs" / "thesis.md"


def test_thesis_map_names_code_that_exists():
    text = THESIS_MD.read_text()
    refs = re.findall(r"`([\w/]+\.py):([\w.]+)`", text)
    assert len(refs) > 60
    missing = [f"{f}:{n}" for f, n in refs
               if not (REPO / f).is_file() or n not in _defined(REPO / f)]
    assert not missing, f"docs/thesis.md names code that does not exist: {missing}"
    for f in set(re.findall(r"`((?:config|vortex_\w+|scripts|test)/[\w/.]+)`", text)):
        assert (REPO / f).exists(), f
    for f, names in re.findall(r"`([\w/]+\.py)` \(((?:`\w+`(?:, )?)+)\)", text):
        for n in re.findall(r"`(\w+)`", names):
            assert n in _defined(REPO / f), (f, n)


def test_thesis_map_covers_every_equation_the_code_cites():
    """An equation number cited in a core's comment is in the map (a new one must be added)."""
    text = THESIS_MD.read_text()
    mapped = set(re.findall(r"\(([3-7]\.\d+[a-e]?)\)", text))
    mapped |= {m.rstrip("abcde") for m in mapped}            # (7.1) is (7.1a) and (7.1b)
    cited = set()
    for f in REPO.glob("vortex_*/*.py"):                   # "(4.4)", "eq. (6.16)"; not sqrt(3.0)
        cited |= set(re.findall(r"(?<![\w.])\(([3-7]\.[1-9]\d*[a-e]?)\)", f.read_text()))
    assert not cited - mapped, f"cited in the code, not in docs/thesis.md: {sorted(cited - mapped)}"


def test_ci_runs_exactly_the_readmes_test_command():
    text = README.read_text()
    block = text[text.index("## The two commands"):]
    block = block[block.index("```\n") + 4:]
    block = block[:block.index("```")]
    commands = [line.split("#")[0].strip() for line in block.splitlines()]
    assert commands == ["scripts/demo", "scripts/test"]
    ci = [line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.startswith("#")]
    assert ci[-1] == "exec ./scripts/test"


def test_readme_is_a_short_front_door():
    assert len(README.read_text().splitlines()) <= 250, \
        "README.md is the front door: put the detail in docs/ and link to it"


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


def _docs_dir(tmp_path, topics, parameters):
    (tmp_path / "topics.md").write_text(topics)
    (tmp_path / "parameters.md").write_text(parameters)
    return tmp_path


def test_update_rewrites_only_the_regions(tmp_path, capsys):
    before = ("# title\n\ntext\n\n<!-- node-table:start -->\n<!-- node-table:end -->\nmiddle\n"
              "<!-- topic-table:start -->\nSTALE ROW\n<!-- topic-table:end -->\nend\n")
    d = _docs_dir(tmp_path, before, "p\n<!-- parameter-tables:start -->\n"
                  "<!-- parameter-tables:end -->\n")
    assert docs.main(["--update", "--docs-dir", str(d)]) == 0
    after = (d / "topics.md").read_text()
    assert after.startswith("# title\n\ntext\n\n<!-- node-table:start -->\n| node |")
    assert "\nmiddle\n" in after and after.endswith("<!-- topic-table:end -->\nend\n")
    assert "STALE ROW" not in after
    assert docs.regions(after, docs.FILES["topics.md"]) == {"topic-table": docs.topic_table(),
                                                            "node-table": docs.node_table()}
    assert docs.regions((d / "parameters.md").read_text(), ["parameter-tables"]) == \
        {"parameter-tables": docs.parameter_tables()}
    assert docs.update_regions(after, docs.FILES["topics.md"]) == after     # idempotent
    capsys.readouterr()
    assert docs.main(["--update-readme", "--docs-dir", str(d)]) == 0         # the old name
    assert capsys.readouterr().out.count("up to date") == 2


def test_update_refuses_missing_markers_and_writes_nothing(tmp_path, capsys):
    topics = "<!-- node-table:start -->\n<!-- node-table:end -->\n"
    d = _docs_dir(tmp_path, topics, "no markers\n")
    assert docs.main(["--update", "--docs-dir", str(d)]) == 2
    assert "topic-table" in capsys.readouterr().err
    assert (d / "topics.md").read_text() == topics
    assert (d / "parameters.md").read_text() == "no markers\n"


def test_main_prints_the_tables(capsys):
    assert docs.main([]) == 0
    out = capsys.readouterr().out
    assert docs.topic_table() in out and docs.node_table() in out
    assert docs.parameter_tables() in out
