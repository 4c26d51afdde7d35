"""hybrid bench classical-set: the IPC selection written from a git clone, with a
manifest that names the commit and every file's source and blob."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from hybrid.bench import classical_set
from hybrid.errors import InputError

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git absent")

DOMAIN = "(define (domain d) (:predicates (p)) (:action a :parameters () :effect (p)))"


def _repo(tmp_path):
    repo = tmp_path / "repo"
    src = repo / "ipc-2000" / "domains" / "toy"
    (src / "instances").mkdir(parents=True)
    (src / "domain.pddl").write_text(DOMAIN)
    for n in (1, 2, 3):
        (src / "instances" / f"instance-{n}.pddl").write_text(
            f"(define (problem p{n}) (:domain d) (:init) (:goal (p)))")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "toy"], check=True)
    sha = subprocess.run([*git, "rev-parse", "HEAD"], check=True, capture_output=True,
                         text=True).stdout.strip()
    return repo / ".git", sha


def test_materialize_writes_the_selection_and_a_manifest(tmp_path):
    git_dir, sha = _repo(tmp_path)
    out = tmp_path / "set"
    rows = classical_set.materialize(git_dir, out, selection={
        "ipc-2000/domains/toy": ("toy", (1, 3))})
    assert sorted(p.name for p in (out / "toy").iterdir()) == [
        "domain.pddl", "instance-1.pddl", "instance-3.pddl"]
    assert (out / "toy" / "domain.pddl").read_text() == DOMAIN
    manifest = json.loads((out / "MANIFEST.json").read_text())
    assert manifest["commit"] == sha and manifest["repo"] == classical_set.REPO
    assert [f["source"] for f in manifest["files"]] == [
        "ipc-2000/domains/toy/domain.pddl", "ipc-2000/domains/toy/instances/instance-1.pddl",
        "ipc-2000/domains/toy/instances/instance-3.pddl"]
    assert all(len(f["blob"]) == 40 for f in manifest["files"]) and len(rows) == 3
    # the written folder is a corpus the search benchmark pairs
    from hybrid.search.corpus import find_problems

    assert [p.name for p in find_problems(out, families=("",))] == ["toy/instance-1", "toy/instance-3"]


def test_a_missing_file_is_one_clear_error(tmp_path):
    git_dir, _ = _repo(tmp_path)
    with pytest.raises(InputError, match="instance-9"):
        classical_set.materialize(git_dir, tmp_path / "set",
                                  selection={"ipc-2000/domains/toy": ("toy", (9,))})


def test_the_default_selection_names_the_issue_instances():
    by_name = {name: nums for name, nums in classical_set.SELECTION.values()}
    assert 32 in by_name["logistics"] and 100 in by_name["blocks"]
    assert {5, 8} <= set(by_name["depots"]) and 20 in by_name["gripper"]
    assert 10 in by_name["transport"]
    assert len(by_name) == 11


def test_the_heldout_selection_shares_no_domain_with_development():
    dev = {src for src in classical_set.SELECTION}
    dev_names = {name for name, _ in classical_set.SELECTION.values()}
    held = classical_set.HELDOUT
    assert len(held) == 15 and not dev & set(held)
    assert not dev_names & {name for name, _ in held.values()}
    assert all(nums == (2, 6, 10) or name == "grid" for name, nums in held.values())


def test_the_cli_writes_the_heldout_rebuild_line(tmp_path, monkeypatch):
    git_dir, sha = _repo(tmp_path)
    monkeypatch.setitem(classical_set.SELECTIONS, "heldout", {"ipc-2000/domains/toy": ("toy", (2,))})
    from hybrid.cli import main

    assert main(["bench", "classical-set", "--git-dir", str(git_dir), "--out",
                 str(tmp_path / "h"), "--selection", "heldout"]) == 0
    manifest = json.loads((tmp_path / "h" / "MANIFEST.json").read_text())
    assert manifest["rebuild"].endswith(f"--commit {sha} --selection heldout")
