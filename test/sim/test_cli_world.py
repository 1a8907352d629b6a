"""Tests of the ``vortex-world`` console script (vortex_sim/world_cli.py): it lists a world, draws
its top view with a recorded track and reports the closest approaches; mistakes are one line."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from conftest import REPO
from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import BagWriter
from vortex_msgs_py.cdr import OdometryEncoder
from vortex_msgs_py.convert import pose_array_msg
from vortex_sim.world_file import load_world
from vortex_sim.world_cli import main

EXE = Path(sys.executable).parent / "vortex-world"


def test_lists_every_object_of_both_layouts(capsys):
    for name in ("robosub_2019", "robosub_2019_b"):
        assert main([name]) == 0
        out = capsys.readouterr().out
        w = load_world(name)
        for o in w.objects:
            assert f"  {o.name} " in out
        for p in w.pingers:
            assert f"{p.frequency_hz:g} Hz" in out
        assert "heads" in out and "tails" in out


def test_draws_the_course_with_a_track_and_reports_approaches(tmp_path, capsys):
    """A recorded track straight through the two-sided buoy: a touch, drawn."""
    w = load_world("robosub_2019")
    buoy = w.object("buoy_1")
    bag = tmp_path / "run.mcap"
    enc = OdometryEncoder()
    with BagWriter(bag, [(C.ODOMETRY.name, C.ODOMETRY.type_name, C.ODOMETRY.qos),
                         (C.PERCEPTION_OBSTACLES.name, C.PERCEPTION_OBSTACLES.type_name,
                          C.PERCEPTION_OBSTACLES.qos)]) as wr:
        for k in range(200):
            s = k / 199
            xy = (1 - s) * np.array([8.0, 0.0]) + s * buoy.position[:2]
            t_ns = k * 100_000_000
            wr.write(C.ODOMETRY.name, enc.encode(t_ns, [xy[0], xy[1], 1.5, 0.0, 0.0, 0.8],
                                                 np.zeros(6)), t_ns)
            rows = w.obstacle_states(t_ns / 1e9)
            wr.write(C.PERCEPTION_OBSTACLES.name, serialize_message(pose_array_msg(t_ns, rows)), t_ns)
    png = tmp_path / "course.png"
    assert main(["robosub_2019", "--bag", str(bag), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "buoy_1 touched at" in out and "collision: none" in out
    assert png.stat().st_size > 50_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mistakes_are_one_line(tmp_path):
    bad = tmp_path / "w.yaml"
    bad.write_text((REPO / "config" / "worlds" /
                    "robosub_2019.yaml").read_text().replace("width_m: 3.048", "width_m: -3.0"))
    for args, words in ((["atlantis"], "no such file"),
                        ([str(bad)], "gate.width_m: must be > 0"),
                        (["robosub_2019", "--png", "x.jpg"], "should end in .png"),
                        (["robosub_2019", "--bag", str(tmp_path / "none.mcap")], "cannot read")):
        r = subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=60)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr
