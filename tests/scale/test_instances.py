"""Instance specs: generated towers and problem-file globs."""

from __future__ import annotations

from pathlib import Path

import pytest

from hybrid.errors import InputError
from hybrid.scale.instances import parse_instances

REPO = Path(__file__).resolve().parents[2]


def test_tower_range_is_deterministic_and_covers_the_range():
    a = parse_instances(["tower:10-29"], count=60, first_seed=0)
    b = parse_instances(["tower:10-29"], count=60, first_seed=0)
    assert a == b and len(a) == 60
    sizes = [s.objects for s in a]
    assert all(10 <= n <= 29 for n in sizes) and len(set(sizes)) > 10
    assert [s.gen_seed for s in a] == list(range(60))
    assert len({s.name for s in a}) == 60


def test_tower_fixed_size_and_generation(tmp_path):
    (spec,) = parse_instances(["tower:5"], count=1, first_seed=3)
    assert spec.name == "tower-5-s3"
    domain, problem, scene = spec.materialize(tmp_path)
    assert Path(domain).is_file() and "(:objects" in Path(problem).read_text()
    assert Path(scene).is_file()


def test_file_glob_finds_domain_and_repository_scenes(monkeypatch):
    monkeypatch.chdir(REPO)
    specs = parse_instances(["pddl/tower/tower-*-s0.pddl"])
    assert specs and all(s.kind == "files" for s in specs)
    for s in specs:
        assert s.domain.endswith("domain.pddl")
        assert s.scene is not None and Path(s.scene).name == Path(s.problem).stem + ".yaml"


@pytest.mark.parametrize("bad", ["tower:x", "tower:9-3", "nothing/here/*.pddl", "tower:3:blocks=1.5"])
def test_bad_specs_are_input_errors(bad):
    with pytest.raises(InputError):
        parse_instances([bad])
