# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What every benchmark shares: the machine's description and BENCHMARKS.md's sections."""

import argparse
import os
from pathlib import Path
import platform
import subprocess
import sys
import time
from typing import Callable

import numpy as np


def machine_description() -> str:
    """Return CPU model, cores, memory, Python and numpy versions, in one line."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    memory = ''
    try:
        pages = os.sysconf('SC_PHYS_PAGES') * os.sysconf('SC_PAGE_SIZE')
        memory = f', {pages / 2 ** 30:.0f} GiB'
    except (ValueError, OSError):
        pass
    return (f'{cpu}, {os.cpu_count()} cores{memory}, {platform.system()} '
            f'{platform.release()}, Python {platform.python_version()}, numpy {np.__version__}'
            ' (one core: numpy does not thread element-wise work)')


def update_section(path: Path, name: str, lines: list[str]) -> None:
    """Replace the section ``name`` of the markdown file ``path`` (appended if absent)."""
    start, end = f'<!-- {name}:start -->', f'<!-- {name}:end -->'
    text = path.read_text(encoding='utf-8') if path.exists() else '# Benchmarks\n'
    block = '\n'.join([start, *lines, end])
    if start in text and end in text:
        before, rest = text.split(start, 1)
        text = before + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip('\n') + '\n\n' + block + '\n'
    path.write_text(text, encoding='utf-8')


def publish(section: str, description: str, results: list[str], reproduce: str,
            update: Path | None) -> None:
    """Print a benchmark's section (what, results, machine, command); with ``update``, write it.

    ``update`` is the BENCHMARKS.md to replace the section in (None: print only).
    """
    lines = [description, '', *results, '', f'Machine: {machine_description()}.', '',
             f'Reproduce: `{reproduce}`']
    print('\n'.join(lines))
    if update:
        update_section(update, section, lines)


def benchmark_parser(doc: str) -> argparse.ArgumentParser:
    """Return a benchmark's parser: described by ``doc``'s first line, with ``--update FILE``."""
    parser = argparse.ArgumentParser(description=doc.split('\n')[0])
    parser.add_argument('--update', metavar='FILE', type=Path,
                        help="replace this benchmark's section of FILE (BENCHMARKS.md)")
    return parser


def child_parser(doc: str) -> argparse.ArgumentParser:
    """Return :func:`benchmark_parser` with the hidden ``--child KIND BAG`` of fresh processes."""
    parser = benchmark_parser(doc)
    parser.add_argument('--child', nargs=2, metavar=('KIND', 'BAG'), help=argparse.SUPPRESS)
    return parser


def run_child(module: str, kind: str, bag: Path) -> list[str]:
    """Run ``python -m module --child KIND BAG`` in a fresh process (its peak RSS its own).

    Returns the fields of the last line it printed.
    """
    result = subprocess.run([sys.executable, '-m', module, '--child', kind, str(bag)],
                            capture_output=True, text=True, check=True)
    return result.stdout.strip().splitlines()[-1].split()


def best_of(function: Callable[[], object], repeats: int) -> float:
    """Return the shortest of ``repeats`` timed calls of ``function`` [s]: the least disturbed."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def reference_workload() -> float:
    """Return the seconds of a fixed pure-Python workload (the machine's speed right now)."""
    def work():
        total = 0.0
        for index in range(300_000):
            total += (index % 7) * 0.5
        return total
    return best_of(work, 5)


def stop_processes(processes: list[subprocess.Popen]) -> None:
    """Ask each process to stop (SIGTERM), then kill the ones still running after 10 s."""
    for process in processes:
        process.terminate()
    for process in processes:
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
