# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The live block: clipped to the terminal on a terminal, plain lines elsewhere."""

import io

from shaker_twin.cli.terminal import LiveBlock


def test_on_a_terminal_the_block_is_clipped_and_redrawn_over_its_own_rows():
    stream = io.StringIO()
    block = LiveBlock(stream, interactive=True, width=lambda: 20)
    block.show(['short', 'a line much wider than the twenty columns of this terminal'])
    block.log('a log line scrolls above, whatever its length, and may wrap')
    block.show(['next', 'block'])
    text = stream.getvalue()
    drawn = [line for line in text.replace('\x1b[2F\x1b[J', '\n').split('\n') if line]
    assert 'a line much wider t' in drawn and all(
        len(line) <= 19 for line in drawn if not line.startswith('a log line'))
    # every redraw moves up exactly the two rows the block took
    assert text.count('\x1b[2F\x1b[J') == 2 and '\x1b[1F' not in text


def test_elsewhere_every_block_is_printed_once_in_full():
    stream = io.StringIO()
    block = LiveBlock(stream, interactive=False, width=lambda: 20)
    wide = 'a line much wider than the twenty columns of this terminal'
    block.show([wide])
    block.show(['next'])
    assert stream.getvalue() == f'{wide}\nnext\n'
