"""The executor protocol on Ray (optional: ``pip install hybrid[ray]``).

Without ``address`` Ray starts a local instance with ``num_cpus = workers``;
with one (``ray://host:10001`` or ``auto``) it connects to a running cluster,
whose nodes need ``hybrid`` installed (and the problem files, for file
instances; generated towers need nothing). Each unit is one Ray task of one
CPU. Tasks are not retried (``max_retries=0``): a unit whose worker dies is
reported as failed -- Ray names the task exactly, so no isolation re-runs are
needed here -- and re-running it is the user's call (``--resume
--retry-failed``).

A local Ray (no ``address``) is private to this sweep, and Ray has no
authentication by default, so anyone who could reach its ports could run code in
it. Two guards, both measured on Ray 2.61:

* **Loopback only.** Ray binds its gRPC servers (GCS, raylet, workers) to
  127.0.0.1 only when the node's address is 127.0.0.1, and ``ray.init`` turns a
  loopback ``_node_ip_address`` back into the machine's routable address. The one
  switch it honours is the one it uses on macOS and Windows (where local clusters
  are the default): ``ray_constants.ENABLE_RAY_CLUSTER`` false makes the node
  address the loopback one. It is set for the duration of ``ray.init`` only and
  put back after (it is read when the node starts; a later ``--address`` run in
  the same process is unaffected). After start-up the node's address is checked,
  and a Ray that ignored the switch is refused rather than left listening on every
  interface.
* **Token authentication** (``RAY_AUTH_MODE=token``) with a random token in a
  private (0700) temporary directory, removed at the end: a connection without the
  token is refused, also from this machine. A ``RAY_AUTH_MODE`` the user set is
  left alone.

``--address`` joins a cluster on its own terms.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import Future
from typing import Any, Self

from hybrid.errors import InputError
from hybrid.scale.units import execute, failed_row


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InputError("--executor ray needs Ray: pip install 'hybrid[ray]'",
                         field="--executor") from None
    return ray


def node_address(ray: Any) -> str:
    """The address the running Ray node advertises and binds its servers to."""
    return str(ray._private.worker.global_worker.node.node_ip_address)


class RayExecutor:
    name = "ray"

    def __init__(self, workers: int = 2, address: str | None = None,
                 inflight_per_worker: int = 2, timeout: float | None = None) -> None:
        if workers < 1:
            raise InputError(f"--workers must be >= 1, got {workers}", field="--workers")
        if timeout is not None and not timeout > 0:
            raise InputError(f"--unit-timeout must be > 0, got {timeout}", field="--unit-timeout")
        self.timeout = timeout
        self.workers = workers
        self.address = address
        self.inflight = max(1, inflight_per_worker) * workers
        self._ray = _import_ray()
        self._own = False
        self._remote: Any = None
        self.startup_s = 0.0
        self._auth_dir: str | None = None  # the local instance's private token directory
        self._saved_env: dict[str, str | None] | None = None

    def start(self) -> RayExecutor:
        """Start (or join) Ray once; ``startup_s`` is what that cost."""
        if self._remote is not None:
            return self
        ray = self._ray
        t0 = time.perf_counter()
        handlers = _python_signal_handlers()
        if not ray.is_initialized():
            kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "logging_level": logging.WARNING}
            try:
                if self.address:
                    ray.init(address=self.address, **kw)
                else:
                    self._private_auth()
                    self._init_on_loopback(num_cpus=self.workers, **kw)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                self._drop_auth()
                raise InputError(f"cannot start Ray ({self.address or 'local'}): {exc}",
                                 field="--address") from None
            self._own = True
            _reinstall(handlers)
        self._remote = ray.remote(num_cpus=1, max_retries=0)(execute)
        self.startup_s = time.perf_counter() - t0
        return self

    def _init_on_loopback(self, **kw: Any) -> None:
        """Start a local Ray whose servers listen on 127.0.0.1 only (see the module
        docstring for why this switch)."""
        ray = self._ray
        from ray._private import ray_constants

        before = ray_constants.ENABLE_RAY_CLUSTER
        ray_constants.ENABLE_RAY_CLUSTER = False
        try:
            ray.init(**kw)
        finally:
            ray_constants.ENABLE_RAY_CLUSTER = before
        ip = node_address(ray)
        if ip != "127.0.0.1":
            ray.shutdown()
            raise RuntimeError(f"Ray started on {ip}, not on the loopback address; "
                               "start a cluster yourself and pass --address")

    def close(self) -> None:
        if self._own and self._ray.is_initialized():
            self._ray.shutdown()
        self._own = False
        self._remote = None
        self._drop_auth()

    def _private_auth(self) -> None:
        """Token authentication for the local instance (see the module docstring).
        The environment is how Ray takes it (it refuses it in ``_system_config``);
        the previous values are put back in :meth:`close`."""
        import os
        import secrets
        import tempfile

        if os.environ.get("RAY_AUTH_MODE"):
            return
        self._auth_dir = tempfile.mkdtemp(prefix="hybrid-ray-auth-")  # 0700
        token = os.path.join(self._auth_dir, "token")
        fd = os.open(token, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(32))
        self._saved_env = {k: os.environ.get(k) for k in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN_PATH")}
        os.environ["RAY_AUTH_MODE"] = "token"
        os.environ["RAY_AUTH_TOKEN_PATH"] = token

    def _drop_auth(self) -> None:
        import os
        import shutil

        saved = self._saved_env
        if saved is not None:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
            self._saved_env = None
        d = self._auth_dir
        if d is not None:
            shutil.rmtree(d, ignore_errors=True)
            self._auth_dir = None

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def submit(self, unit: Any) -> Future:
        self.start()
        return self._remote.remote(unit).future()

    def _row(self, ref: Any, unit: Any, expired: bool = False) -> dict[str, Any]:
        ray = self._ray
        try:
            row = ray.get(ref)
        except ray.exceptions.WorkerCrashedError as exc:
            row = failed_row(unit, f"worker process died: {exc}")
        except ray.exceptions.RayError as exc:
            msg = (f"timed out after {self.timeout:g} s (task cancelled)" if expired
                   else f"{type(exc).__name__}: {exc}")
            row = failed_row(unit, msg)
        row.setdefault("executor", self.name)
        return row

    def map_unordered(self, units: Iterable[Any]) -> Iterator[dict[str, Any]]:
        """Rows as tasks finish. The timeout counts from a task's submission; up to
        ``2 x workers`` tasks are queued, so it includes some queueing."""
        self.start()
        ray = self._ray
        todo = iter(units)
        inflight: dict[Any, tuple[Any, float]] = {}
        expired: set[Any] = set()
        exhausted = False
        while True:
            while not exhausted and len(inflight) < self.inflight:
                try:
                    u = next(todo)
                except StopIteration:
                    exhausted = True
                    break
                inflight[self._remote.remote(u)] = (u, time.perf_counter())
            if not inflight:
                return
            wait_s = None
            if self.timeout is not None:
                first = min(t for _, t in inflight.values())
                wait_s = max(0.0, first + self.timeout - time.perf_counter())
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=wait_s)
            if not ready:
                now = time.perf_counter()
                for ref, (_u, t) in inflight.items():
                    if ref not in expired and now - t >= self.timeout:  # type: ignore[operator]
                        expired.add(ref)
                        ray.cancel(ref, force=True)
                continue
            for ref in ready:
                unit, _t = inflight.pop(ref)
                yield self._row(ref, unit, ref in expired)


def _python_signal_handlers() -> dict[int, Any]:
    """SIGINT's and SIGTERM's Python handlers (main thread only: elsewhere none can be set)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}


def _reinstall(handlers: dict[int, Any]) -> None:
    """Put back the handlers ``ray.init`` replaced: its core installs a C handler on
    SIGTERM that prints "SIGTERM received" and aborts, so ``hybrid sweep --executor
    ray`` ended with exit 134 instead of its own SIGTERM handling (143, the finished
    rows kept, "rerun with --resume"). Python still reports its own handler (the
    replacement was below it), so each one is set again."""
    import signal

    for sig, h in handlers.items():
        if h is not None:
            signal.signal(sig, h)
