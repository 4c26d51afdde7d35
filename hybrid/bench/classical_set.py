"""The classical benchmark set: IPC instances written out of a git checkout, with a manifest.

Third-party PDDL is not committed here; this benchmark materializes a fixed
selection from a clone of ``potassco/pddl-instances`` (the IPC archive, one
folder per domain with ``domain.pddl`` and ``instances/instance-N.pddl``, the
numbering the issues use: logistics i32, blocks i100, depots i5 ...) into
``--out``, one folder per domain, and writes ``MANIFEST.json`` there (the
repository, the commit, and for every file its source path and blob id), so
``hybrid bench search-pddl --corpus OUT`` runs on a set anyone can rebuild.

Usage::

    git clone https://github.com/potassco/pddl-instances
    hybrid bench classical-set --git-dir pddl-instances/.git --out /tmp/classical

Only ``git show`` / ``git rev-parse`` are used, so a bare mirror works too.
One row per written file.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

DESCRIPTION = "write the classical IPC set (logistics, blocks, depots, ...) from a git clone"

REPO = "potassco/pddl-instances"

# domain folder in the repository -> (folder written, instance numbers): a spread of
# sizes per domain, including the large ones that issue 16 names
SELECTION: dict[str, tuple[str, tuple[int, ...]]] = {
    "ipc-2000/domains/logistics-strips-typed": ("logistics", (4, 16, 32)),
    "ipc-2000/domains/blocks-strips-typed": ("blocks", (20, 50, 100)),
    "ipc-2002/domains/depots-strips-automatic": ("depots", (1, 5, 8)),
    "ipc-1998/domains/gripper-round-1-strips": ("gripper", (2, 10, 20)),
    "ipc-2008/domains/transport-sequential-satisficing-strips": ("transport", (1, 5, 10)),
    "ipc-2008/domains/elevator-sequential-satisficing-strips": ("elevators", (1, 5, 10)),
    "ipc-2000/domains/elevator-strips-simple-typed": ("miconic", (10, 50, 100)),
    "ipc-2008/domains/sokoban-sequential-satisficing-strips": ("sokoban", (1, 5, 10)),
    "ipc-2004/domains/satellite-strips": ("satellite", (2, 6, 10)),
    "ipc-2002/domains/zenotravel-strips-automatic": ("zenotravel", (3, 8, 12)),
    "ipc-2006/domains/rovers-propositional": ("rovers", (2, 8, 14)),
}

# held out: domains the search was never tuned on, instances 2, 6 and 10 of each
# (fixed before the first run; grid has five), for measuring on unseen problems
HELDOUT: dict[str, tuple[str, tuple[int, ...]]] = {
    f"ipc-{src}": (name, (1, 3, 5) if name == "grid" else (2, 6, 10)) for src, name in (
        ("2002/domains/driverlog-strips-automatic", "driverlog"),
        ("2000/domains/freecell-strips-typed", "freecell"),
        ("2004/domains/pipesworld-no-tankage-nontemporal-strips", "pipesworld"),
        ("2006/domains/tpp-propositional", "tpp"),
        ("2006/domains/storage-propositional", "storage"),
        ("2006/domains/trucks-propositional", "trucks"),
        ("2008/domains/scanalyzer-3d-sequential-satisficing-strips", "scanalyzer"),
        ("2008/domains/woodworking-sequential-satisficing-strips", "woodworking"),
        ("2011/domains/barman-sequential-satisficing", "barman"),
        ("2011/domains/floor-tile-sequential-satisficing", "floortile"),
        ("2011/domains/parking-sequential-satisficing", "parking"),
        ("2011/domains/visit-all-sequential-satisficing", "visitall"),
        ("2011/domains/no-mystery-sequential-satisficing", "nomystery"),
        ("1998/domains/grid-round-2-strips", "grid"),
        ("1998/domains/movie-round-1-strips", "movie"),
    )}
SELECTIONS = {"development": SELECTION, "heldout": HELDOUT}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--git-dir", required=True, metavar="DIR",
                        help=f"git directory of a clone of {REPO} (e.g. pddl-instances/.git)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="folder to write the set into (created; files are overwritten)")
    parser.add_argument("--commit", default="HEAD", help="commit to read (default HEAD)")
    parser.add_argument("--selection", choices=sorted(SELECTIONS), default="development",
                        help="development: the domains the search was tuned on (default); "
                             "heldout: 15 other domains, for results on unseen problems")


def _git(git_dir: Path, *args: str) -> bytes:
    from hybrid.errors import InputError

    try:
        return subprocess.run(["git", "--git-dir", str(git_dir), *args], check=True,
                              capture_output=True).stdout
    except FileNotFoundError:
        raise InputError("git is not installed (needed to read the clone)",
                         field="--git-dir") from None
    except subprocess.CalledProcessError as exc:
        msg = exc.stderr.decode(errors="replace").strip().splitlines()
        raise InputError(f"git {' '.join(args)}: {msg[-1] if msg else 'failed'}",
                         file=git_dir, field="--git-dir") from None


def materialize(git_dir: Path, out: Path, commit: str = "HEAD",
                selection: dict[str, tuple[str, tuple[int, ...]]] | None = None) -> list[dict]:
    """Write the selection and ``MANIFEST.json``; one row per file."""
    sel = SELECTION if selection is None else selection
    sha = _git(git_dir, "rev-parse", commit).decode().strip()
    rows: list[dict] = []
    for src, (name, numbers) in sel.items():
        folder = out / name
        folder.mkdir(parents=True, exist_ok=True)
        files = [(f"{src}/domain.pddl", "domain.pddl")]
        files += [(f"{src}/instances/instance-{n}.pddl", f"instance-{n}.pddl") for n in numbers]
        for path, dest in files:
            blob = _git(git_dir, "rev-parse", f"{sha}:{path}").decode().strip()
            (folder / dest).write_bytes(_git(git_dir, "show", f"{sha}:{path}"))
            rows.append({"domain": name, "file": dest, "source": path, "blob": blob})
    which = next((k for k, v in SELECTIONS.items() if v is sel), None)
    flag = f" --selection {which}" if which and which != "development" else ""
    manifest = {"repo": REPO, "commit": sha,
                "rebuild": f"hybrid bench classical-set --git-dir CLONE/.git --out DIR "
                           f"--commit {sha}{flag}",
                "files": rows}
    (out / "MANIFEST.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return rows


def run(args: argparse.Namespace) -> list[dict]:
    return materialize(Path(args.git_dir), Path(args.out), args.commit,
                       SELECTIONS[args.selection])
