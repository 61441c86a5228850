# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``repair``: recover the bag of a recorder that was killed mid-write.

``repair BAG -o NEW`` keeps every complete message of BAG (an mcap file cut off after its last
complete chunk, or an sqlite3 database, with or without metadata.yaml) and writes them, with
their topics, types and QoS offers, to the new bag NEW. Exit code 0, or 2 when nothing can be
recovered.
"""

import sys
from typing import Sequence

from shaker_twin.bags.repair import recover
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import CommandParser, new_path
from shaker_twin.process import EXIT_OK

PROG = 'repair'


def _parser() -> CommandParser:
    parser = CommandParser(prog=PROG, description='Recover a bag whose recorder '
                           'died: keep every complete message, write a valid bag.')
    parser.add_argument('bag', help='the damaged bag folder (or its .mcap / .db3 file)')
    parser.add_argument('-o', '--output', required=True, metavar='DIR', type=new_path,
                        help='new bag folder')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    return parser


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    kept = recover(args.bag, args.output, args.storage)
    print(f'{PROG}: kept {sum(kept.values())} messages in {args.output}: '
          + ', '.join(f'{topic} {count}' for topic, count in sorted(kept.items())))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``repair``; see ``repair --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
