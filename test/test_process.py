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
