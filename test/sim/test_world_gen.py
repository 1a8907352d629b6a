"""Generated courses (vortex_sim/world_gen.py, vortex-world generate): every course of 20 seeds
passes the checks of the shipped ones (test/worldchecks.py), two seeds differ, a seed gives the
same bytes every time, a generated course loads from its file and by name like a shipped one,
and a bad seed is one line naming it."""
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from worldchecks import WORLD_CHECKS, angle_between
from vortex_common.config import ConfigError
from vortex_sim.scenario import scenario_from_dict
from vortex_sim.world_file import load_world
from vortex_sim.world_cli import main
from vortex_sim.world_gen import SEED_MAX, world_yaml

SEEDS = range(20)


@pytest.fixture(scope="module", params=SEEDS, ids=lambda s: f"seed{s}")
def world(request):
    return load_world(f"generated:{request.param}")


@pytest.mark.parametrize("check", WORLD_CHECKS, ids=lambda c: c.__name__)
def test_every_generated_course_passes_the_world_checks(world, check):
    check(world)


def test_the_courses_vary_in_what_is_drawn():
    """Across the 20 seeds: both gate sides, both turns of each marker, courses turned in odom
    all round, one and two obstacles, both kinds of buoy on either side."""
    worlds = [load_world(f"generated:{s}") for s in SEEDS]
    def small_on_the_right(w):
        gate = w.object("gate")
        right = np.array([-math.sin(gate.yaw), math.cos(gate.yaw)])
        return float((gate.refs[1, :2] - gate.position[:2]) @ right) > 0.0   # the divider
    sides = {small_on_the_right(w) for w in worlds}
    assert sides == {True, False}
    for k in range(2):
        turns = {np.sign(math.remainder(w.objects_of("path_marker")[k].shape[1].yaw
                                        - w.objects_of("path_marker")[k].shape[0].yaw, 2 * math.pi))
                 for w in worlds}
        assert turns == {-1.0, 1.0}
    heads = sorted(w.start_yaw("heads") % (2 * math.pi) for w in worlds)
    assert max(np.diff(heads + [heads[0] + 2 * math.pi])) < math.radians(120)
    assert {len(w.obstacles) for w in worlds} == {1, 2}
    assert {w.objects_of("buoy")[0].kind for w in worlds} == {"two_sided", "three_sided"}
    starts = [ob.start for w in worlds for ob in w.obstacles]
    assert len(set(starts)) == len(starts)


def test_two_seeds_differ_and_one_seed_gives_the_same_bytes(tmp_path):
    a, b = world_yaml(3), world_yaml(4)
    assert a != b
    assert load_world("generated:3").object("gate").position[:2] @ [1, 1] != \
        load_world("generated:4").object("gate").position[:2] @ [1, 1]
    # the same seed in a fresh interpreter (no cache): the same bytes as the command writes
    out = tmp_path / "g3.yaml"
    assert main(["generate", "--seed", "3", "--out", str(out)]) == 0
    fresh = subprocess.run([sys.executable, "-c", "import sys; from vortex_sim.world_gen import "
                            "world_yaml; sys.stdout.write(world_yaml(3))"],
                           capture_output=True, text=True, check=True).stdout
    assert out.read_bytes() == a.encode() == fresh.encode()


def test_a_generated_file_loads_like_a_shipped_world(tmp_path):
    out = tmp_path / "course.yaml"
    assert main(["generate", "--seed", "11", "--out", str(out)]) == 0
    from_file, by_name = load_world(out), load_world("generated:11")
    assert [o.name for o in from_file.objects] == [o.name for o in by_name.objects]
    for a, b in zip(from_file.objects, by_name.objects):
        np.testing.assert_array_equal(a.position, b.position)
    assert yaml.safe_load(out.read_text())["name"] == "generated_11"
    # a scenario names the course without a file, with its own obstacles too
    doc = {"world": "generated:11", "mission": "robosub_2019", "start": {"coin_flip": "tails"},
           "depth_m": 0.3}
    sc = scenario_from_dict(doc, "s.yaml")
    assert sc.world.name == "generated_11" and len(sc.world.obstacles) == len(by_name.obstacles)
    assert angle_between(sc.eta0[5], by_name.start_yaw("tails")) < 1e-12
    sc = scenario_from_dict({**doc, "obstacles": []}, "s.yaml")
    assert sc.world.obstacles == ()


@pytest.mark.parametrize("seed", ["-1", "abc", "1.5", str(SEED_MAX + 1), ""])
def test_a_bad_seed_is_one_line_exit_2(capsys, seed):
    assert main(["generate", "--seed", seed]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vortex-world: error: --seed:"), err


@pytest.mark.parametrize("name", ["generated:", "generated:x", "generated:-3"])
def test_a_bad_generated_name_in_a_scenario_names_the_field(name):
    with pytest.raises(ConfigError, match=r"^s\.yaml: world: generated:") as exc:
        scenario_from_dict({"world": name, "mission": "robosub_2019",
                            "start": {"coin_flip": "heads"}}, "s.yaml")
    assert "\n" not in str(exc.value)
