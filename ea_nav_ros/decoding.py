"""Image decoding off the executor: one worker thread, the newest message of each topic only.

Why: the node's executor has three threads. When RGB and depth callbacks decoded on them, a few
large PNGs (an 8000 x 8000 frame inflates to 192 MB) occupied all three for seconds and neither
the control tick nor the watchdog could run: no cmd_vel at all after a moving command. Now the
subscription callbacks only hand the message over (:meth:`LatestDecoder.submit`, a dict store
under a lock) and return; a single daemon thread decodes. When decoding falls behind, a newer
message of the same topic replaces the pending one (it is counted as handled, ``on_dropped``),
so the work per topic is bounded by one decode at a time and the inputs simply go stale, which
stops the robot with a WARN like any stale input. OpenCV and numpy release the GIL while they
work, so decoding does not stall the Python threads either.

Pure Python (threading); no rclpy.
"""

from __future__ import annotations

import sys
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

__all__ = ['LatestDecoder']


class LatestDecoder:
    """``handle(topic, msg, arrival_ns)`` runs on the worker for each message not replaced by a
    newer one of its topic before its turn; ``on_dropped(topic)`` for each replaced one."""

    def __init__(
        self,
        handle: Callable[[str, Any, int], None],
        on_dropped: Callable[[str], None],
        name: str = 'ea_nav_decode',
    ) -> None:
        self._handle = handle
        self._on_dropped = on_dropped
        self._pending: OrderedDict[str, tuple[Any, int]] = OrderedDict()  # oldest topic first
        self._cond = threading.Condition()
        self._closed = False
        self._busy = False
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, topic: str, msg: Any, arrival_ns: int) -> None:
        """Queue ``msg``; a pending older message of ``topic`` is dropped."""
        with self._cond:
            if self._closed:
                return
            replaced = topic in self._pending
            self._pending[topic] = (msg, arrival_ns)
            if replaced:
                self.dropped += 1
            self._cond.notify()
        if replaced:
            self._on_dropped(topic)

    def idle(self) -> bool:
        """Nothing pending and nothing being decoded (tests and the replay wait on it)."""
        with self._cond:
            return not self._pending and not self._busy

    def close(self, timeout_s: float = 1.0) -> bool:
        """Stop taking messages, drop the pending ones, wait (bounded) for the one being
        decoded; False if it was still running after ``timeout_s``."""
        with self._cond:
            self._closed = True
            self._pending.clear()
            self._cond.notify_all()
        if self._thread is threading.current_thread():
            return True
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                topic, (msg, arrival_ns) = self._pending.popitem(last=False)
                self._busy = True
            try:
                self._handle(topic, msg, arrival_ns)
            except Exception as exc:  # the handler reports its own; the worker must live on
                print(f'ea_nav: image decode worker: {exc!r}', file=sys.stderr)
            finally:
                with self._cond:
                    self._busy = False
