"""Worker processes for ``mcts-parallel`` (:mod:`hybrid.search.mcts_parallel`).

Each tree of the strategy lives in a spawned process that builds it from a
pickled payload and then serves one round per message over a pipe; the
strategy (the driver) keeps the rounds, the merge and the answer. Kept apart
from the strategy so search imports no process machinery until a run with
``processes=true`` asks for it.
"""

from __future__ import annotations

import os
import pickle
import threading
import traceback
from typing import Any

from hybrid.search.mcts_parallel import Tree


def _tree_main(conn: Any, parent: int, kernel_signal: bool) -> None:
    """Worker process: build a tree from the pickled payload, then serve steps. It ends
    with its driver (:func:`hybrid.scale.executor.die_with_parent`): a tree mid-round
    never reads the pipe that would tell it, so a killed ``hybrid plan`` left its trees
    searching until their round ended."""
    from hybrid.scale.executor import die_with_parent

    die_with_parent(parent, kernel_signal)
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
        task, backend, stop_at_goal, limits, opts = pickle.loads(conn.recv())
        tree = Tree(task, backend, stop_at_goal, limits, opts)
        conn.send(("ok", None))
    except Exception:  # noqa: BLE001
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg[0] != "step":
            return
        try:
            conn.send(("ok", tree.step(msg[1], msg[2], msg[3])))
        except Exception:  # noqa: BLE001
            conn.send(("error", traceback.format_exc()))
            return


class RemoteTree:
    """The driver's handle on a tree in a spawned process (a pipe)."""

    def __init__(self, ctx: Any, payload: bytes) -> None:
        self.conn, child = ctx.Pipe()
        # the kernel's death signal follows the thread that forks: only ask for it from
        # the main thread, which lives as long as the driver (die_with_parent)
        main = threading.current_thread() is threading.main_thread()
        self.proc = ctx.Process(target=_tree_main, args=(child, os.getpid(), main), daemon=True)
        self.proc.start()
        child.close()
        self.conn.send(payload)

    def _reply(self) -> Any:
        try:
            status, value = self.conn.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"mcts-parallel: tree worker {self.proc.pid} died "
                               f"(exit code {self.proc.exitcode})") from None
        if status != "ok":
            raise RuntimeError(f"mcts-parallel: tree worker failed:\n{value}")
        return value

    def ready(self) -> None:
        self._reply()

    def send_step(self, frac: float, slice_s: float | None, incoming: dict) -> None:
        self.conn.send(("step", frac, slice_s, incoming))

    def close(self) -> None:
        """Tell the worker to exit (it is idle between rounds)."""
        try:
            self.conn.send(("close",))
        except (BrokenPipeError, OSError):
            pass

    def reap(self) -> None:
        """Stop the process without waiting for its interpreter to tear down (that
        would eat into the caller's time limit); a worker still busy mid-round (the
        search was interrupted) is stopped the same way: nobody needs its answer."""
        if self.proc.is_alive():
            self.proc.terminate()
        self.proc.join(timeout=0.05)
        self.conn.close()
