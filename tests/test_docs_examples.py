"""Every example in the `--help` texts and the README runs as written.

Each command is extracted from the text a user reads (argparse epilogs, the README's
``bash`` blocks and its one-line commands in backticks) and run in a scratch
directory that holds the repository's ``pddl/``, ``geometry/`` and ``examples/``, so
relative paths resolve as they do in a checkout. Every command is first parsed by
the real CLI parser (a renamed flag fails here in milliseconds); then:

- commands of a ``bash`` block, the README's one-liners and the help examples are
  *run*, in the order they are written (the README's ``validate`` reads the report
  its ``plan`` wrote), each with a time limit;
- a few are run with a change, each said in :data:`CHANGED` (why: the commands of
  the README's "Measured" table are benchmarks of minutes to hours, so they are
  parsed only; ``rerun FILE`` opens a GUI viewer, so its file is read back instead;
  ``pip install`` / ``python -m pytest`` are this environment and this suite);
- commands with ``...`` are fragments (``hybrid sweep ... --resume``) and are
  parsed without the ellipsis.

The whole file runs in about a minute on two cores.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hybrid.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RUN_TIMEOUT_S = 120

# command prefix -> what is run instead, and why (see the module docstring)
CHANGED = {
    "rerun ": "the viewer is a GUI: the recording is read back with rerun.chunk.RrdReader",
    "python -m pytest": "this is the test suite itself",
    "mypy hybrid": "the type check CI runs beside this suite (README command 2), not an example",
    "pip install": "the environment running this test is that install",
    "python3 -m venv": "the environment running this test is that install",
    ". .venv/bin/activate": "the environment running this test is that install",
}


# Examples run shortened, so that this file stays near a minute on two cores:
# regex on the command -> (text to replace, or "" to append; the replacement; why).
# Each still runs the same command end to end, with a smaller budget.
SHORTENED = {
    r"--search (beam|best-first)\b(?!.*--levels)": (
        "", "--max-evaluations 150",
        ("without a time limit beam and best-first spend the default 2000 level-1 evaluations "
        "(10 s unloaded, 45 s on a busy machine); 150 still give a tower with its full path")),
    r"--time-limit 30": ("--time-limit 30", "--time-limit 30 --patience 2",
                         ("MCTS searches until the limit or until its best has not improved for "
                         "the patience (10 s by default); 2 s of it leave the same 30 s budget")),
    r"^hybrid bench symbolic": ("", "--objects 10 20",
                                "the default sizes go to 100 objects (10 s); tests/symbolic cover it"),
}


def _commands_in(text: str) -> list[str]:
    """Shell lines (continuations joined, comments dropped) that start with hybrid
    or another program, from a help epilog or a bash block."""
    out: list[str] = []
    cur = ""
    for raw in text.splitlines():
        line = raw.strip()
        if not cur and (not line or line.startswith("#")):
            continue
        cur = (cur + " " + line) if cur else line
        if cur.endswith("\\"):
            cur = cur[:-1].rstrip()
            continue
        cmd = re.sub(r"\s+#.*$", "", cur).strip()
        cur = ""
        if cmd:
            out.append(cmd)
    return out


def help_examples() -> list[tuple[str, str]]:
    """(where, command) for each example line of every ``--help`` text."""
    parser = build_parser()
    found: list[tuple[str, str]] = []

    def walk(p: argparse.ArgumentParser, name: str) -> None:
        epi = p.epilog or ""
        if "examples:" in epi:
            block = epi.split("examples:", 1)[1].split("\n\n", 1)[0]
            found.extend((f"{name} --help", c) for c in _commands_in(block) if c.startswith("hybrid"))
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for sub, sp in a.choices.items():
                    walk(sp, f"{name} {sub}")

    walk(parser, "hybrid")
    # a fragment (`hybrid sweep ... --resume`) stands for the example before it
    # plus its own options: parsed so
    full: dict[str, str] = {}
    out = []
    for where, cmd in found:
        sub = " ".join(cmd.split()[:2])
        if "..." in cmd and sub in full:
            cmd = cmd.replace(f"{sub} ...", full[sub], 1)
            where += " (fragment, after the example before it)"
        elif "..." not in cmd:
            full[sub] = cmd
        out.append((where, cmd))
    return out


def readme_commands() -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(to run, to parse only): the ``bash`` blocks and one-line backticked commands
    of paragraphs; the commands in the tables (benchmarks) are parsed only."""
    text = README.read_text()
    run: list[tuple[str, str]] = []
    parse: list[tuple[str, str]] = []
    blocks = re.split(r"^```.*$", text, flags=re.MULTILINE)
    for i, chunk in enumerate(blocks):
        if i % 2 == 1:  # inside a fence
            fence = re.findall(r"^```(.*)$", text, flags=re.MULTILINE)[i - 1].strip()
            if fence == "bash":
                for c in _commands_in(chunk):
                    for part in (p.strip() for p in c.split("&&")):
                        run.append(("README bash block", part))
            continue
        for line in chunk.splitlines():
            m = re.fullmatch(r"`(hybrid [^`]+)`", line.strip())
            if m:
                run.append(("README", m.group(1)))
            elif line.lstrip().startswith("|"):  # a table row: its last cell is the command
                cells = [c.strip() for c in line.strip().strip("|").split("|")]
                for cmd in re.findall(r"`(?:time )?(hybrid [^`]+)`", cells[-1]):
                    parse.append(("README table", re.sub(r"\[([^\]]*)\]", r"\1", cmd)))
    return run, parse


def _argv(cmd: str) -> list[str]:
    return shlex.split(cmd)


def _parses(cmd: str) -> None:
    argv = _argv(cmd)
    assert argv[0] == "hybrid", cmd
    try:
        build_parser().parse_args(argv[1:])
    except SystemExit as exc:  # argparse's way of saying no
        raise AssertionError(f"does not parse: {cmd}") from exc


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("examples")
    for name in ("pddl", "geometry", "examples"):
        (d / name).symlink_to(ROOT / name)
    (d / "docs").mkdir()
    return d


def _run(cmd: str, cwd: Path) -> subprocess.CompletedProcess:
    argv = _argv(cmd)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if argv[0] == "hybrid":
        argv = [sys.executable, "-m", "hybrid", *argv[1:]]
    elif argv[0] == "python":
        argv = [sys.executable, *argv[1:]]
    return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=RUN_TIMEOUT_S, check=False)


def test_there_are_examples_to_check():
    run, parse = readme_commands()
    assert len(help_examples()) >= 6 and len(run) >= 6 and len(parse) >= 5


@pytest.mark.parametrize("where,cmd", help_examples() + readme_commands()[0] + readme_commands()[1])
def test_every_documented_hybrid_command_parses(where, cmd):
    if not cmd.startswith("hybrid"):
        pytest.skip(f"not a hybrid command: {cmd}")
    _parses(cmd)


def _as_run(cmd: str) -> tuple[str, str | None]:
    """The command to run for ``cmd`` and why it differs (None: as written)."""
    for pattern, (old, new, why) in SHORTENED.items():
        if re.search(pattern, cmd):
            return (cmd.replace(old, new) if old else f"{cmd} {new}"), why
    return cmd, None


def test_the_readme_and_help_examples_run(scratch):
    """README first (its commands build on each other), then the help examples; an
    identical command is run once."""
    run, _ = readme_commands()
    done: set[str] = set()
    for where, cmd in run + help_examples():
        changed = next((why for pre, why in CHANGED.items() if cmd.startswith(pre)), None)
        if changed:
            if cmd.startswith("rerun "):
                from rerun.chunk import RrdReader

                rrd = scratch / _argv(cmd)[1]
                assert rrd.exists(), f"{cmd}: no recording (the README writes it earlier)"
                assert any(True for _ in RrdReader(str(rrd)).stream())
            continue
        if cmd.startswith("hybrid sweep"):
            continue  # 50 instances x 5 seeds: parsed above; tests/scale run real sweeps
        cmd, why = _as_run(cmd)
        if cmd in done:
            continue
        done.add(cmd)
        t0 = time.perf_counter()
        r = _run(cmd, scratch)
        print(f"{time.perf_counter() - t0:6.1f} s  {cmd}" + (f"   ({why})" if why else ""))
        assert r.returncode == 0, f"{where}: {cmd}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
        assert "Traceback" not in r.stderr, cmd
    # the Python API block, as a script
    api = re.search(r"### Python API\s+```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
    assert api, "the README's Python API block"
    (scratch / "api_example.py").write_text(api.group(1))
    t0 = time.perf_counter()
    r = _run("python api_example.py", scratch)
    print(f"{time.perf_counter() - t0:6.1f} s  the README's Python API block")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "(pick" in r.stdout and "True" in r.stdout
