"""The suite's xdist groups (test/conftest.py) name what exists: a fixture renamed or a test
moved would otherwise silently make a shared SIL run twice or start a long test last."""
from __future__ import annotations

import ast

import conftest as C


def _fixtures_defined(path) -> set[str]:
    """The fixtures a test file defines (functions decorated with ``pytest.fixture``)."""
    def is_fixture(d: ast.expr) -> bool:
        d = d.func if isinstance(d, ast.Call) else d
        return isinstance(d, ast.Attribute) and d.attr == "fixture"
    return {f.name for f in ast.walk(ast.parse(path.read_text()))
            if isinstance(f, ast.FunctionDef) and any(map(is_fixture, f.decorator_list))}


def _files() -> dict[str, object]:
    return {p.name: p for p in (C.REPO / "test").rglob("test_*.py")}


def test_every_shared_fixture_is_defined_and_taken_by_a_test_of_its_file():
    files = _files()
    for name, fixtures in C.SHARED_FIXTURES.items():
        assert name in files, name
        defined = _fixtures_defined(files[name])
        takes = set().union(*C._fixtures_of(files[name]).values())
        for fixture in fixtures:
            for bare in fixture.removesuffix("[]").split("|"):
                assert bare in defined, (name, bare, defined)
                assert bare in takes, (name, bare)


def test_every_first_group_is_a_group_or_a_test_that_exists():
    groups = {f"shared:{n}:{f.removesuffix('[]').split('|')[0]}"
              for n, fs in C.SHARED_FIXTURES.items() for f in fs}
    for first in C.FIRST_GROUPS:
        if "::" in first:                                  # a test's node id: its own group
            file, _, test = first.partition("::")
            assert (C.REPO / file).is_file(), first
            assert test in C._fixtures_of(C.REPO / file), first
            assert C.xdist_group(first) is None, first
        else:
            assert first.partition("[")[0] in groups, (first, sorted(groups))


def test_a_test_that_takes_a_shared_fixture_is_in_its_group_and_others_go_alone():
    sil = "test/system/test_sil.py::"
    # "runs|run": the tests of either fixture share one group
    assert C.xdist_group(sil + "test_runs_are_deterministic") == "shared:test_sil.py:runs"
    assert C.xdist_group(sil + "test_one_answer_per_step[composed]") == "shared:test_sil.py:runs"
    assert C.xdist_group(sil + "test_a_dying_node_stops_the_run_and_is_named") is None
    # "full[]": a group per parameter
    sup = "test/system/test_supervisor_sil.py::"
    assert (C.xdist_group(sup + "test_the_full_mission_completes_with_each_tasks_states_in_order"
                          "[mission_heads]")
            == "shared:test_supervisor_sil.py:full[mission_heads]")
    assert C.xdist_group("test/sim/test_study.py::test_every_shipped_study_loads") == \
        "shared:shipped_study"
