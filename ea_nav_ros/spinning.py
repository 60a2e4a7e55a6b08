"""Running rclpy nodes: spin until Ctrl-C, stop timers, shut executors down and wait for their
callbacks.

Shared by the console entry points (``ea_nav_node``, ``ea_nav_sim_bridge``), the bag replay and
the demo, so that every one of them ends the same way.
"""

from __future__ import annotations

import gc
import sys
import threading
import time
import warnings
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

__all__ = [
    'SpinThread',
    'TimerGate',
    'raise_keyboard_interrupt',
    'shutdown_executor',
    'spin',
    'spin_until',
    'startup_failed',
    'wait_until',
]

# what Python says of an rclpy callback taken by an executor and never run
_DROPPED_HANDLER = r"coroutine 'Executor\._make_handler\.<locals>\.handler' was never awaited"


def shutdown_executor(executor, timeout_s: float = 2.0) -> bool:
    """Shut an executor down and wait (bounded) for the callbacks it already dispatched.

    rclpy 7.1's ``Executor.shutdown`` returns without waiting for them, and a
    MultiThreadedExecutor's worker could then take from an entity that is being destroyed;
    its private thread pool's workers are joined here, for at most ``timeout_s`` [s] in all, so
    that a hung callback (a model that never returns) cannot hang the shutdown. Returns False
    when a worker was still busy then.

    Callbacks the executor had taken but not run are dropped with it; Python would warn for
    each at garbage collection ("coroutine ... handler was never awaited"), which is expected
    at a shutdown, so they are collected here with that one warning silenced.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings('ignore', message=_DROPPED_HANDLER, category=RuntimeWarning)
        executor.shutdown(timeout_sec=timeout_s)
        pool = getattr(executor, '_executor', None)
        idle = True
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
            deadline = time.monotonic() + timeout_s
            for thread in list(getattr(pool, '_threads', ())):
                thread.join(max(0.0, deadline - time.monotonic()))
            idle = not any(t.is_alive() for t in getattr(pool, '_threads', ()))
        gc.collect()
    return idle


def spin_until(executor, stop: threading.Event, poll_s: float) -> None:
    """``executor.spin_once`` until ``stop`` is set or the context ends, waiting at most
    ``poll_s`` [s] each time (so a stop is seen within it); the loop of :func:`spin` with
    ``stop`` and of :class:`SpinThread`."""
    while not stop.is_set() and executor.context.ok():
        executor.spin_once(timeout_sec=poll_s)


def spin(
    node,
    num_threads: int,
    before_shutdown: Callable[[], None] | None = None,
    stop: threading.Event | None = None,
    poll_s: float = 0.05,
) -> int:
    """Spin ``node`` on a MultiThreadedExecutor until Ctrl-C, an external shutdown or, when
    given, ``stop`` is set; then ``before_shutdown()`` (while the context is still up), shut
    down and destroy. Returns 0.

    With ``stop`` the executor waits at most ``poll_s`` [s] at a time, so the main thread (the
    only one Python runs signal handlers on) gets back to Python at least that often, even when
    no timer fires (``use_sim_time`` with no /clock): a signal is always seen within ``poll_s``.
    """
    executor = MultiThreadedExecutor(num_threads=num_threads)
    executor.add_node(node)
    try:
        if stop is None:
            executor.spin()
        else:
            spin_until(executor, stop, poll_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if before_shutdown is not None:
            before_shutdown()
        shutdown_executor(executor, timeout_s=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


class SpinThread:
    """An executor spun on a daemon thread until :meth:`close`, which ends the spinning before
    it shuts the executor down.

    rclpy 7.1's ``Executor.shutdown`` destroys the executor's own guard conditions at once, and
    ``Executor.spin`` running on another thread then fails while it builds or waits on its wait set
    (``InvalidHandle: cannot use Destroyable``, or ``AttributeError: 'NoneType' object has no
    attribute 'handle'``; measured: 23 of 300 start/shutdown cycles). Here the thread calls
    ``spin_once(timeout_sec=poll_s)`` until told to stop, as :func:`spin` does, so the shutdown
    always happens after the thread has left the executor; a stop is seen within ``poll_s`` [s].
    """

    def __init__(self, executor, poll_s: float = 0.05, name: str = 'ea_nav_spin') -> None:
        self.executor = executor
        self._poll_s = float(poll_s)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> SpinThread:
        if not self._thread.is_alive() and not self._stop.is_set():
            self._thread.start()
        return self

    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def _run(self) -> None:
        try:
            spin_until(self.executor, self._stop, self._poll_s)
        except ExternalShutdownException:
            pass

    def stop(self, timeout_s: float = 2.0) -> bool:
        """End the spinning (bounded wait); False if the thread was still in a callback."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def close(self, timeout_s: float = 2.0) -> bool:
        """:meth:`stop`, then :func:`shutdown_executor`; False if either was cut short."""
        stopped = self.stop(timeout_s)
        return shutdown_executor(self.executor, timeout_s) and stopped


def raise_keyboard_interrupt(signum, frame) -> None:
    """A signal handler (SIGTERM) that ends a spin the way Ctrl-C does."""
    raise KeyboardInterrupt


def startup_failed(program: str, exc: BaseException) -> int:
    """Print why ``program`` could not start in one line, shut rclpy down; returns 1."""
    print(f'{program}: {exc}', file=sys.stderr)
    rclpy.try_shutdown()
    return 1


def wait_until(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.0005) -> bool:
    """Poll ``predicate`` every ``poll_s`` [s] until it is true (True) or ``timeout_s`` [s]
    has passed (False)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll_s)
    return True


class TimerGate:
    """Lets timer callbacks run until :meth:`stop`, and waits for the ones running then.

    Cancelling rclpy timers while an executor spins races it (it may then call a cancelled
    timer), so a stopped gate leaves the timers firing and their callbacks return at once.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._busy = 0  # callbacks inside the gate now
        self._stopped = False

    def enter(self) -> bool:
        """At the start of a callback: False once stopped (return at once), else True and
        :meth:`leave` must follow."""
        with self._lock:
            if self._stopped:
                return False
            self._busy += 1
            return True

    def leave(self) -> None:
        with self._lock:
            self._busy -= 1

    def stop(self, timeout_s: float) -> bool:
        """Close the gate, wait up to ``timeout_s`` [s] for the callbacks inside; False when
        one was still running then."""
        with self._lock:
            self._stopped = True
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if self._busy == 0:
                    return True
            time.sleep(0.005)
        return False
