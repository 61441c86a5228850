# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What every process shares: giving freed heap memory back to the system."""

import ctypes
import json
import subprocess
import sys

import pytest

# a fresh process, so that the pytest process's own heap does not blur the figures: 64 MiB in
# blocks below glibc's mmap threshold (so on the heap), one block kept above them (so the
# heap's top cannot shrink on its own), the rest freed
_FRAGMENTED_HEAP = '''
import json
from shaker_twin.process import release_free_heap
def resident():
    return int(open('/proc/self/statm').read().split()[1]) * 4096 / 2**20
blocks = [bytearray(64 * 1024) for _ in range(1024)]
kept = bytearray(64 * 1024)
del blocks
freed = resident()
released = release_free_heap()
print(json.dumps([released, freed, resident()]))
'''


def _glibc() -> bool:
    try:
        ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return False
    return True


@pytest.mark.skipif(not _glibc(), reason='not glibc: there is no malloc_trim to call')
def test_the_free_pages_below_a_live_block_go_back_to_the_system():
    out = subprocess.run([sys.executable, '-c', _FRAGMENTED_HEAP], capture_output=True,
                         text=True, timeout=60, check=True).stdout
    released, freed, after = json.loads(out)
    # freed but resident until the trim: most of the 64 MiB goes back
    assert released is True and freed - after > 48, (freed, after)


# a fresh process: a 4 MiB block freed (glibc then raises its mmap threshold past 1 MiB), then
# a 1 MiB block kept: is it a mapping of its own (given back whole when freed) or in the heap?
_LARGE_BLOCK = '''
import json, sys
from shaker_twin.process import pin_mmap_threshold
pinned = pin_mmap_threshold() if sys.argv[1] == 'pinned' else None
def heap_kib():
    lines = open('/proc/self/smaps').read().splitlines()
    for index, line in enumerate(lines):
        if line.endswith('[heap]'):
            return next(int(entry.split()[1]) for entry in lines[index:]
                        if entry.startswith('Rss:'))
    return 0
freed = bytearray(4 * 2**20)
del freed
before = heap_kib()
block = bytearray(b'x' * 2**20)
print(json.dumps([pinned, heap_kib() - before]))
'''


@pytest.mark.skipif(not _glibc(), reason='not glibc: there is no mallopt to call')
def test_a_pinned_mmap_threshold_keeps_large_blocks_out_of_the_heap():
    def run(mode):
        out = subprocess.run([sys.executable, '-c', _LARGE_BLOCK, mode], capture_output=True,
                             text=True, timeout=60, check=True).stdout
        return json.loads(out)
    _, grown_unpinned = run('default')
    pinned, grown_pinned = run('pinned')
    # glibc's own adjustment puts the block in the main heap; pinned, it is mapped apart
    assert grown_unpinned >= 900, grown_unpinned
    assert pinned is True and grown_pinned < 100, grown_pinned
