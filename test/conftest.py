"""Shared fixtures: the vehicle description and the repository's config directory."""
from pathlib import Path

import pytest

from vortex_control.vehicle import load_vehicle

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle(REPO / "config" / "vehicle.yaml")
