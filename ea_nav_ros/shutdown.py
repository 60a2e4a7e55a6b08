"""Ctrl-C and SIGTERM for the node process: always answered, whatever the process inherited.

Why this module exists (the cold-start hang of tests/test_node_process.py): a program started in
the background by a non-interactive shell (``bash scripts/test.sh ... &``, a CI script, a
supervisor written in sh) inherits SIGINT and SIGQUIT as *ignored* (POSIX). Python installs its
KeyboardInterrupt handler only when SIGINT is at its default at start-up, and rclpy installs none
with ``SignalHandlerOptions.NO``; so such a node ignored Ctrl-C and kept its last command.
:func:`install` sets the handlers explicitly, first thing, before torch is imported.

Phases (:class:`Phase`), each with its own answer to a signal:

* ``IMPORTING`` (module imports, nothing published, no DDS participant): exit 0 at once with one
  line on stderr; waiting for torch to finish importing would take seconds.
* ``STARTING`` (rclpy up, the node being built, the checkpoint loading): ``KeyboardInterrupt``,
  which ``main`` turns into exit 0 after shutting rclpy down. No command was published yet.
* ``RUNNING``: only a flag is set (:attr:`ShutdownSignals.requested`); the spin loop polls it
  every ``SPIN_POLL_S`` and publishes the final zero. No exception is raised inside executor or
  lock code, so nothing can be left half-done or holding a lock.
* ``STOPPING``: further signals are ignored; the stop itself is bounded.

Pure Python (signal, os, threading); no rclpy.
"""

from __future__ import annotations

import enum
import os
import signal
import threading

__all__ = ['SPIN_POLL_S', 'Phase', 'ShutdownSignals', 'install']

SPIN_POLL_S = 0.05  # the spin loop's longest wait [s]: a signal is seen within this


class Phase(enum.Enum):
    IMPORTING = 'importing'
    STARTING = 'starting'
    RUNNING = 'running'
    STOPPING = 'stopping'


class ShutdownSignals:
    """SIGINT/SIGTERM handling of one process (use the module's :data:`SIGNALS`)."""

    def __init__(self, program: str = 'ea_nav') -> None:
        self.program = program
        self.phase = Phase.IMPORTING
        self.requested = threading.Event()
        self.signal_name: str | None = None

    def install(self) -> None:
        """Handle SIGINT and SIGTERM here, even if the process inherited them ignored. Only
        from the main thread (signal.signal's rule); elsewhere a no-op."""
        if threading.current_thread() is not threading.main_thread():
            return
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._handle)

    def enter(self, phase: Phase) -> None:
        self.phase = phase

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.phase is Phase.STOPPING:
            return
        self.signal_name = name
        self.requested.set()
        if self.phase is Phase.IMPORTING:
            line = f'{self.program}: {name} during start-up, nothing published; exiting\n'
            os.write(2, line.encode())
            os._exit(0)
        if self.phase is Phase.STARTING:
            raise KeyboardInterrupt


SIGNALS = ShutdownSignals()


def install() -> ShutdownSignals:
    """Install the process's handlers (idempotent) and return them."""
    SIGNALS.install()
    return SIGNALS
