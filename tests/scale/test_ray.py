"""Ray executor (local, num_cpus=2): the same rows as the process pool, failures as rows.

Skipped when Ray is not installed (it is an optional extra: pip install 'hybrid[ray]').
"""

from __future__ import annotations

import pytest

pytest.importorskip("ray")

from hybrid.scale.ray_executor import RayExecutor
from hybrid.scale.sweep import read_rows, run_sweep
from hybrid.scale.testing import FaultUnit
from hybrid.scale.units import rows_agree


@pytest.fixture(scope="module")
def ray_ex():
    ex = RayExecutor(2).start()
    yield ex
    ex.close()


def test_ray_rows_equal_process_pool_rows(ray_ex, small_units, pooled_rows, tmp_path):
    out = tmp_path / "ray.jsonl"
    res = run_sweep(small_units, ray_ex, out)
    assert res.computed == len(small_units) and res.failed == 0
    rows, _ = read_rows(out)
    assert {r["key"] for r in rows} == set(pooled_rows)
    for r in rows:
        assert r["executor"] == "ray" and r["status"] == "ok"
        ref = pooled_rows[r["key"]]
        assert rows_agree(r, ref), (r, ref)


def test_ray_worker_that_raises_or_dies_is_a_failed_row(ray_ex):
    units = [FaultUnit("a", "ok", 1), FaultUnit("x", "exit", 2), FaultUnit("r", "raise", 3),
             FaultUnit("b", "ok", 4)]
    rows = {r["key"]: r for r in ray_ex.map_unordered(units)}
    assert set(rows) == {u.key for u in units}
    assert rows[units[0].key]["value"] == 2 and rows[units[3].key]["value"] == 8
    assert rows[units[1].key]["status"] == "failed"
    assert "died" in rows[units[1].key]["error"]
    assert rows[units[2].key]["status"] == "failed"
    assert "raised on purpose" in rows[units[2].key]["error"]


def test_ray_task_past_the_timeout_is_cancelled_and_reported(ray_ex):
    # 15 s, not 3: the timeout counts from submission, and on a loaded 2-core machine
    # the quick unit's worker alone took longer than 3 s to start
    ray_ex.timeout = 15.0
    try:
        units = [FaultUnit("slow", "ok", 1, delay=120), FaultUnit("quick", "ok", 2)]
        rows = {r["key"]: r for r in ray_ex.map_unordered(units)}
    finally:
        ray_ex.timeout = None
    assert rows[units[1].key]["value"] == 4
    assert rows[units[0].key]["status"] == "failed"
    assert "timed out after 15 s" in rows[units[0].key]["error"]


def test_local_ray_refuses_connections_without_its_token(ray_ex):
    # issue 19: a local Ray listened on all interfaces with no authentication
    import os
    import subprocess
    import sys

    import ray

    assert os.environ.get("RAY_AUTH_MODE") == "token"
    token = os.environ["RAY_AUTH_TOKEN_PATH"]
    assert os.stat(token).st_mode & 0o077 == 0 and os.stat(os.path.dirname(token)).st_mode & 0o077 == 0
    addr = ray._private.worker.global_worker.node.gcs_address
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    # the client keeps the loopback address (by default Ray rewrites it to the routable
    # one, where nothing listens any more: see the loopback test below)
    env["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    r = subprocess.run([sys.executable, "-c", f"import ray; ray.init(address={addr!r}); print('IN')"],
                       env=env, check=False, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "IN" not in r.stdout.split()
    assert "AuthenticationError" in r.stderr or "token" in r.stderr.lower()


def _listening_addresses(pids: set[int]) -> list[str]:
    """Local addresses of the TCP sockets in LISTEN state that ``pids`` hold, read
    from /proc (no ``ss``/``psutil`` needed)."""
    import os

    inodes: set[str] = set()
    for pid in pids:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                try:
                    target = os.readlink(f"/proc/{pid}/fd/{fd}")
                except OSError:
                    continue
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            next(f)
            for line in f:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:  # 0A: LISTEN
                    out.append(cols[1].split(":")[0])
    return out


def _ray_pids() -> set[int]:
    import os

    pids = {os.getpid()}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    cmd = f.read().decode(errors="replace")
            except OSError:
                continue
            if "gcs_server" in cmd or "raylet" in cmd or cmd.startswith("ray::") or "ray/_private" in cmd:
                pids.add(int(d))
    return pids


def test_local_ray_listens_on_loopback_only(ray_ex):
    # issue 19: the GCS, raylet and workers listened on all interfaces (``*:PORT``)
    import sys

    import ray

    if not sys.platform.startswith("linux"):
        pytest.skip("reads /proc")
    assert ray.get(ray.remote(lambda: 1).remote()) == 1  # at least one worker is up
    addrs = _listening_addresses(_ray_pids())
    assert len(addrs) >= 3, addrs  # GCS, raylet, a worker at least
    loopback = {"0100007F", "0000000000000000FFFF00000100007F"}  # 127.0.0.1 as v4, v4-mapped v6
    assert set(addrs) <= loopback, addrs
    # and the GCS port is closed on the machine's routable address
    import socket

    from ray._private.services import node_ip_address_from_perspective

    port = int(ray._private.worker.global_worker.node.gcs_address.rsplit(":", 1)[1])
    routable = node_ip_address_from_perspective()
    if routable.startswith("127."):
        return
    with socket.socket() as s, pytest.raises(OSError):
        s.settimeout(5)
        s.connect((routable, port))


_TERM_AFTER_START = r"""
import os, signal, sys
from hybrid.scale.ray_executor import RayExecutor
signal.signal(signal.SIGTERM, lambda *a: sys.exit(143))  # what hybrid sweep installs
ex = RayExecutor(1).start()
os.kill(os.getpid(), signal.SIGTERM)
"""


def test_sigterm_after_ray_starts_reaches_pythons_handler():
    # issue 19: ray.init puts its own C handler on SIGTERM (prints "SIGTERM received"
    # and aborts): `hybrid sweep --executor ray` ended with exit 134, not 143
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _TERM_AFTER_START], capture_output=True, text=True,
                       timeout=180, check=False)
    assert r.returncode == 143, r.stderr[-2000:]
