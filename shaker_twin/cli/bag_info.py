# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``bag_info BAG``: what a bag holds, as ``ros2 bag info`` prints it; ``--json`` for scripts.

Named ``bag_info``, not ``info``: on PATH that would hide GNU info. The summary is
:mod:`shaker_twin.bags.info`'s. A damaged or cut-off bag ends with one line naming the file and
what is wrong (``repair`` named where it helps), exit code 2.
"""

import argparse
import json
import sys
from typing import Sequence

from shaker_twin.bags.info import bag_info, format_info
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import CommandParser
from shaker_twin.process import EXIT_OK

PROG = 'bag_info'


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description='Say what a bag holds: files, size, '
                           'storage, span, and each topic with its type and message count.')
    parser.add_argument('bag', help='a rosbag2 folder, or one .mcap or .db3 file')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    return parser


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    info = bag_info(args.bag)
    print(json.dumps(info.as_json(), indent=2) if args.json else format_info(info))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bag_info``; see ``bag_info --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
