# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A live block of lines at the bottom of a terminal, with log lines scrolling above it.

On a terminal the block is redrawn in place; elsewhere (a pipe, a file, CI) each update is
printed once as plain lines, so logs stay readable. On a terminal each line of the block is
clipped to the terminal's width: a line that wrapped would take two rows, and the redraw, which
moves up one row per line, would then overwrite the wrong rows.
"""

import shutil
import sys
import threading
from typing import Callable, TextIO


class LiveBlock:
    """Thread-safe: any thread may :meth:`log` a line or :meth:`show` a new block."""

    def __init__(self, stream: TextIO = sys.stdout, interactive: bool | None = None,
                 width: Callable[[], int] | None = None):
        self._stream = stream
        self._interactive = stream.isatty() if interactive is None else interactive
        #: The terminal's width now, in columns (asked at every draw: the window may change).
        self._width = width or (lambda: shutil.get_terminal_size().columns)
        self._lock = threading.Lock()
        self._block: list[str] = []
        self._drawn = 0

    def _erase(self) -> None:
        if self._interactive and self._drawn:
            # cursor to the start of the block's first line, then clear to the end
            self._stream.write(f'\x1b[{self._drawn}F\x1b[J')
        self._drawn = 0

    def _draw(self) -> None:
        if self._block:
            lines = self._block
            if self._interactive:
                # one column short: some terminals wrap a line that fills the last column
                columns = max(1, self._width() - 1)
                lines = [line[:columns] for line in lines]
            self._stream.write('\n'.join(lines) + '\n')
            self._drawn = len(lines) if self._interactive else 0

    def log(self, line: str) -> None:
        """Print ``line`` above the block."""
        with self._lock:
            self._erase()
            self._stream.write(line.rstrip('\n') + '\n')
            if self._interactive:
                self._draw()
            self._stream.flush()

    def show(self, lines: list[str]) -> None:
        """Replace the block (redrawn in place on a terminal, printed once elsewhere)."""
        with self._lock:
            self._erase()
            self._block = list(lines)
            self._draw()
            self._stream.flush()

    def close(self) -> None:
        """Leave the last block on the screen, below everything else."""
        with self._lock:
            self._drawn = 0
            self._stream.flush()


def progress_bar(prog: str, done: float, total: float, width: int = 30) -> str:
    """Return ``prog: [#####.....]  12.3 / 60.0 s  20%`` for ``done`` of ``total`` seconds."""
    fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
    filled = int(round(fraction * width))
    return f'{prog}: [{"#" * filled}{"." * (width - filled)}] {done:7.1f} / {total:.1f} s ' \
        f'{fraction:4.0%}'
