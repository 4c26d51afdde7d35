"""Shared, loaded-once inputs: parsing the tower domain costs seconds (unified-planning)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM6 = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE6 = ROOT / "geometry/tower-6-s0.yaml"


@pytest.fixture(scope="session")
def tower6_problem():
    import hybrid

    return hybrid.load(DOMAIN, PROBLEM6, scene=SCENE6)
