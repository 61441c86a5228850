# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What every process of the package shares, nodes and commands alike.

Exit codes, the base of the errors that mean the user gave something wrong, the one-line form
of such an error, :class:`StopRequest` (Ctrl-C and SIGTERM as a request to stop), and
:func:`release_free_heap` (memory freed given back to the system) with
:func:`pin_mmap_threshold` (large blocks mapped on their own, always). It sits
below ``nodes/`` and ``cli/`` and imports nothing of them, nor of rclpy.
"""

import ctypes
import functools
import signal
import threading
from typing import Callable

from shaker_twin.model.errors import ModelError

#: Exit codes of every command and node: 0 success, 1 a check failed, 2 unusable input.
EXIT_OK, EXIT_CHECK_FAILED, EXIT_USAGE = 0, 1, 2


class UserError(ValueError):
    """Base of the errors that mean the user gave something unusable (a file, a bag, an option).

    The message says what, and names the file, topic or option at fault.
    """


class CommandError(UserError):
    """A command line that cannot be carried out; the message says what to change."""


#: The errors that mean the user gave something wrong; anything else is a bug and keeps its
#: traceback.
USER_ERRORS = (ModelError, UserError)

#: The line ``record`` prints once it hears every topic it records (supervisors wait for it).
RECORD_READY_LINE = 'recording every topic asked for'
#: How ``record``'s lines about what its bag lacks begin (supervisors collect them).
#: The last says that crank samples at the bag's ends have no outputs in it: a loss in a bag
#: meant to hold the whole run (bringup's), the cut of a recording taken while the crank runs.
RECORD_ENDS_PREFIX = 'record: unmatched at the ends:'
RECORD_PROBLEM_PREFIXES = ('record: lost:', 'record: not recorded:', 'record: never seen:',
                           RECORD_ENDS_PREFIX)


def user_error_line(prog: str, error: Exception | str) -> str:
    """Return ``prog: error: ...`` on one line, whatever line breaks the error's text has."""
    return f'{prog}: error: {" ".join(str(error).split())}'


class StopRequest:
    """Set by Ctrl-C (SIGINT) or SIGTERM, for the commands that run until they are stopped.

    Creating one installs the handlers (replacing rclpy's, which these commands turn off so
    that they can finish their work, such as closing a bag, before rclpy shuts down).
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        #: The name of the first signal received (``SIGINT``, ``SIGTERM``), or None.
        self.signal_name: str | None = None
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)

    def _on_signal(self, number, _frame) -> None:
        self.signal_name = self.signal_name or signal.Signals(number).name
        self.event.set()

    def is_set(self) -> bool:
        """Return whether a stop was asked for."""
        return self.event.is_set()

    def set(self) -> None:
        """Ask for a stop from the program itself (end of --duration, a node died)."""
        self.event.set()

    def wait(self, seconds: float) -> bool:
        """Wait up to ``seconds`` for a stop; return whether one was asked for."""
        return self.event.wait(seconds)


@functools.cache
def _glibc(name: str) -> Callable[..., int] | None:
    """Return the C library's function ``name``, or None where it has none (musl, macOS)."""
    try:
        return getattr(ctypes.CDLL(None), name)
    except (OSError, AttributeError):
        return None


#: mallopt's parameter number for the size from which glibc maps a block on its own.
_M_MMAP_THRESHOLD = -3
#: The size pinned: glibc's own starting value [bytes].
MMAP_THRESHOLD_BYTES = 128 * 1024


def pin_mmap_threshold(size: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Map every block of ``size`` bytes or more on its own, for good (glibc); False elsewhere.

    glibc starts by mapping blocks of 128 KiB or more on their own and unmapping them when
    freed, but the first time it unmaps a larger one it raises that threshold to the block's
    size (up to 32 MiB), and from then on such blocks come from the main heap, where a few
    small live allocations above them keep the pages resident. A recorder allocates
    megabyte-sized blocks all the time (a bag's chunk buffer): pinned, its main heap held 7 MiB
    less, and flat, through an hour at 1 kHz (RELIABILITY.md, run 23). Setting the threshold
    turns that adjustment off.
    """
    mallopt = _glibc('mallopt')
    if mallopt is None:
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, size))


def release_free_heap() -> bool:
    """Give the C heap's free pages back to the system (glibc's ``malloc_trim``); False elsewhere.

    glibc returns freed memory to the system only from the top of its main heap: a long-running
    process whose buffers come and go (a recorder's message and chunk buffers, Fast DDS's
    receive buffers) keeps every freed page below a live allocation resident, and its RSS
    creeps up with the heap's fragmentation (the recorder's hour, RELIABILITY.md). The trim
    releases the free pages wherever they lie; it takes well under a millisecond on a heap of
    about 100 MiB and does not move live memory.
    """
    trim = _glibc('malloc_trim')
    if trim is None:
        return False
    trim(0)
    return True
