"""Finding and loading a world (no ROS): a world file in ``config/worlds/`` or a path, or a
generated course (``generated:N``, :mod:`vortex_sim.world_gen`)."""
from __future__ import annotations

import os
from typing import Any

from vortex_common.config import config_path, load_yaml

from .world import World, world_from_dict
from .world_gen import seed_of, world_dict


def world_path(name_or_path: str | os.PathLike[str]) -> os.PathLike[str]:
    """The file of a world: a path as given, or a bare name such as ``robosub_2019`` in
    ``config/worlds/``; ConfigError if there is none (a generated course has no file:
    :func:`world_data`)."""
    p = str(name_or_path)
    if not os.path.exists(p) and not p.endswith((".yaml", ".yml")):
        p = os.path.join("worlds", p + ".yaml")
    return config_path(p)


def world_data(name_or_path: str | os.PathLike[str]) -> tuple[dict[str, Any], str]:
    """The mapping of a world and where it came from: a world file (as :func:`world_path`
    finds it), or ``generated:N``, the course :mod:`vortex_sim.world_gen` draws from seed N
    (no file needed)."""
    seed = seed_of(str(name_or_path))
    if seed is not None:
        return world_dict(seed), str(name_or_path)
    resolved = world_path(name_or_path)
    return load_yaml(resolved), str(resolved)


def load_world(name_or_path: str | os.PathLike[str]) -> World:
    """Load a world file; a bare name such as ``robosub_2019`` means
    ``config/worlds/robosub_2019.yaml``, ``generated:17`` the course drawn from seed 17
    (``vortex-world generate --seed 17`` writes its file)."""
    return world_from_dict(*world_data(name_or_path))
