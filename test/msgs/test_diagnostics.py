"""The node base's health (vortex_msgs_py/diagnostics.py), shaped like diagnostic_updater: each
task fills a status, the updater composes them into the one status a node publishes."""
from __future__ import annotations

from collections import Counter

from vortex_msgs_py.convert import DIAG_ERROR, DIAG_OK, DIAG_WARN
from vortex_msgs_py.diagnostics import (CallbackTimes, Rejections, Status, Updater,
                                        counters_task)


def test_a_status_has_the_worst_level_and_every_finding_worst_first():
    st = Status()
    assert (st.level, st.message) == (DIAG_OK, "OK")
    st.merge_summary(DIAG_OK, "fine")
    assert (st.level, st.message) == (DIAG_OK, "fine")
    for level, msg in ((DIAG_WARN, "a"), (DIAG_ERROR, "b"), (DIAG_WARN, "c")):
        st.merge_summary(level, msg)
    assert (st.level, st.message) == (DIAG_ERROR, "b; a; c")      # an OK one is left out
    st.summary(DIAG_WARN, "only")
    assert (st.level, st.message) == (DIAG_WARN, "only")


def test_the_updater_composes_its_tasks_in_order_level_first():
    up = Updater(node=None, period=None)            # not published: composed on demand only

    def first(stat):
        stat.merge_summary(DIAG_WARN, "w")
        stat.add("x", 1)

    def second(stat):
        stat.merge_summary(DIAG_ERROR, "e")
        stat.add("y", "two")
    up.add("first", first)
    up.add("second", second)
    assert up.run() == (DIAG_ERROR, "e; w", [("level", "ERROR"), ("x", 1), ("y", "two")])
    up.force_update()                               # without a period: nothing to publish
    assert up.last_status is None


def test_rejections_are_reported_once_with_the_last_reason():
    rejected, reason = Counter(), {}
    task = Rejections(rejected, reason)
    rejected["wrench"] += 3
    reason["wrench"] = "not finite"
    st = Status()
    task(st)
    assert (st.level, st.message) == (DIAG_WARN, "rejected 3 wrench in the last 1 s: not finite")
    st = Status()
    task(st)                                        # nothing new since
    assert (st.level, st.message) == (DIAG_OK, "OK")


def test_callback_times_and_counters_are_values():
    times = CallbackTimes()
    times.durations.extend([1000 * k for k in range(1, 101)])       # 1..100 us
    st = Status()
    times(st)
    counters_task(Counter({"/wrench": 2}), Counter({"/odometry": 5}), Counter())(st)
    assert st.values == [("callbacks in the period", 100), ("callback time p50 [us]", "51.0"),
                         ("callback time p99 [us]", "100.0"), ("callback time max [us]", "100.0"),
                         ("published /wrench", 2), ("received /odometry", 5)]
    assert not times.durations                      # a period's times are reported once
