# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Command-line options every command checks the same way, before any work.

Numbers are finite and inside their range, files and folders usable; a value that is not
gives one line, ``prog: error: argument --name: ...``, and exit code 2 (:class:`CommandParser`).
The types here are what argparse calls on each value, as ros2bag's verbs share theirs.
"""

import argparse
import math
import os
from pathlib import Path
import re
import sys
from typing import Callable, NoReturn, Sequence

from shaker_twin.model.mechanism.geometry import TRAYS

#: The longest a command may be asked to run [s]: ten years; beyond it is a typo.
LONGEST_RUN_S = 3.2e8


class CommandParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (``prog: error: ...``) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message`` on one line and exit 2 (argparse prints the usage)."""
        text = ' '.join(message.split())
        self.exit(2, f'{self.prog}: error: {text} (see {self.prog} --help)\n')


def number(low: float | None = None, high: float | None = None, *, low_open: bool = False,
           integer: bool = False) -> Callable[[str], float | int]:
    """Return an argparse type: a finite number in [low, high] (``low_open``: above low).

    ``integer`` asks for a whole number. The error names the range and the value given.
    """
    kind = 'a whole number' if integer else 'a number'
    bounds = []
    if low is not None:
        bounds.append(f'{"above" if low_open else "at least"} {low:g}')
    if high is not None:
        bounds.append(f'at most {high:g}')
    wanted = kind + (' ' + ' and '.join(bounds) if bounds else '')

    def parse(text: str) -> float | int:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'must be {wanted}, got {text!r}') from None
        if not math.isfinite(value) or (low is not None and (
                value < low or (low_open and value == low))) or (
                high is not None and value > high):
            raise argparse.ArgumentTypeError(f'must be {wanted}, got {text}')
        return value
    parse.__name__ = wanted
    setattr(parse, 'checked_number', True)   # test_options finds the checked types
    return parse


def positive(high: float | None = None) -> Callable[[str], float]:
    """Return an argparse type: a finite number above 0 (and at most ``high``)."""
    return number(0.0, high, low_open=True)


def non_negative(high: float | None = None) -> Callable[[str], float]:
    """Return an argparse type: a finite number, 0 or more (and at most ``high``)."""
    return number(0.0, high)


def duration() -> Callable[[str], float]:
    """Return an argparse type for a run's length in seconds: above 0, at most ten years."""
    return positive(LONGEST_RUN_S)


def existing_file(text: str) -> str:
    """Argparse type: a file that exists and can be read."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f'{text}: no such file' if not path.exists()
                                         else f'{text}: not a file')
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f'{text}: cannot be read')
    return text


def existing_folder(text: str) -> str:
    """Argparse type: a folder that exists."""
    if not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f'{text}: no such folder')
    return text


def new_path(text: str) -> str:
    """Argparse type: a path that does not exist yet, in a folder that exists and is writable.

    For the bag folders the commands write (rosbag2 refuses to write into an existing one).
    """
    path = Path(text)
    if path.exists():
        raise argparse.ArgumentTypeError(f'{text}: exists already; choose a new name')
    _writable_parent(path, text)
    return text


def output_file(text: str) -> str:
    """Argparse type: a file to write (replaced if it exists), in a writable folder."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: is a folder')
    _writable_parent(path, text)
    return text


def output_figure(text: str) -> str:
    """Argparse type: a PNG file to write; missing folders on its way are made."""
    path = Path(text)
    if path.suffix.lower() != '.png':
        raise argparse.ArgumentTypeError(f'writes a PNG: name the file *.png, got {text}')
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: is a folder')
    _writable_ancestor(path, text)
    return text


def output_folder(text: str) -> str:
    """Argparse type: a folder to write into: one that exists, or one to make (with parents)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: is a file, not a folder')
    if path.is_dir():
        if not os.access(path, os.W_OK):
            raise argparse.ArgumentTypeError(f'{text}: cannot be written')
        return text
    _writable_ancestor(path, text)
    return text


def _writable_parent(path: Path, text: str) -> None:
    parent = path.parent if str(path.parent) else Path('.')
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: folder {parent} does not exist')
    if not os.access(parent, os.W_OK):
        raise argparse.ArgumentTypeError(f'{text}: folder {parent} cannot be written')


def _writable_ancestor(path: Path, text: str) -> None:
    # the folders on the way are made by the command: the nearest that exists must be writable
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: {ancestor} is a file, not a folder')
    if not os.access(ancestor, os.W_OK):
        raise argparse.ArgumentTypeError(f'{text}: folder {ancestor} cannot be written')


def add_params_file(parser: argparse.ArgumentParser, what: str) -> None:
    """Add the shared ``--params-file FILE`` option; ``what`` says what the command reads."""
    parser.add_argument('--params-file', metavar='FILE', type=existing_file,
                        help=f"ros__parameters YAML: {what} (default: the package's "
                        'config/shaker_twin.yaml)')


def per_tray(count: int, option: str, limit: float) -> Callable[[str], tuple[str, list[float]]]:
    """Return an argparse type for ``TRAY=X[,Y,...]`` (``count`` numbers, each |x| <= limit)."""
    def parse(text: str) -> tuple[str, list[float]]:
        tray, _, values = text.partition('=')
        if tray not in TRAYS:
            raise argparse.ArgumentTypeError(f'unknown tray {tray!r}; trays are '
                                             + ', '.join(TRAYS))
        try:
            numbers = [float(v) for v in values.split(',')]
        except ValueError:
            raise argparse.ArgumentTypeError(f'{values!r} is not a number list') from None
        if len(numbers) != count:
            raise argparse.ArgumentTypeError(f'{option} takes TRAY={",".join(["X"] * count)}')
        if not all(math.isfinite(n) and abs(n) <= limit for n in numbers):
            raise argparse.ArgumentTypeError(f'{option}: each number must be finite and at '
                                             f'most {limit:g} in size, got {values}')
        return tray, numbers
    parse.__name__ = f'TRAY={",".join(["X"] * count)}'
    setattr(parse, 'checked_number', True)   # test_options finds the checked types
    return parse


def regex(text: str) -> re.Pattern[str]:
    """Return an argparse type's value: ``text`` compiled as a regular expression."""
    try:
        return re.compile(text)
    except re.error as error:
        raise argparse.ArgumentTypeError(f'not a regular expression: {error}') from None


def split_ros_args(argv: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """Return (the command's own arguments, the ROS arguments) of ``argv`` (default sys.argv).

    The ROS arguments are every ``--ros-args ... [--]`` block, as ``ros2 run`` nodes take them
    (``-r __ns:=/line2``, ``-p use_sim_time:=true``, ``--log-level``, ``-r old:=new``);
    they go to rclpy, the rest to argparse. The ROS list starts with ``--ros-args`` when it is
    not empty.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros, inside = [], [], False
    for item in argv:
        if item == '--ros-args':
            inside = True
            ros.append(item)
        elif inside and item == '--':
            inside = False
        elif inside:
            ros.append(item)
        else:
            own.append(item)
    return own, ros


def warn(prog: str, message: str) -> None:
    """Say on stderr, on one line, that a legal value is odd (the command goes on)."""
    print(f'{prog}: warning: {message}', file=sys.stderr)
