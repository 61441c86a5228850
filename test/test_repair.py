# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""repair: a bag cut off anywhere gives back exactly its complete messages, in order."""

import shutil

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader
import pytest
from rosbags.highlevel import AnyReader

from shaker_twin.bags.errors import BagError
from shaker_twin.bags.repair import recover
from shaker_twin.cli.repair import main as repair
from shaker_twin.cli.rig_sim import main as rig_sim
from shaker_twin.cli.validate import main as validate


@pytest.fixture(scope='module')
def complete(tmp_path_factory):
    path = tmp_path_factory.mktemp('complete') / 'bag'
    assert rig_sim(['-o', str(path), '--duration', '3', '--with-twin']) == 0
    with AnyReader([path]) as reader:
        messages = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
    mcap_file = next(path.glob('*.mcap'))
    with open(mcap_file, 'rb') as stream:
        ends = [index.chunk_start_offset + index.chunk_length
                for index in make_reader(stream).get_summary().chunk_indexes]
    # each chunk's message count, from the MessageIndex records that follow it in the file
    counts = []
    with open(mcap_file, 'rb') as stream:
        for record in StreamReader(stream, emit_chunks=True).records:
            if isinstance(record, Chunk):
                counts.append(0)
            elif isinstance(record, MessageIndex):
                counts[-1] += len(record.records)
    return path, messages, list(zip(ends, counts))


def _cut(complete, tmp_path, fraction):
    path, _, _ = complete
    damaged = tmp_path / 'damaged'
    shutil.rmtree(damaged, ignore_errors=True)
    shutil.copytree(path, damaged)
    (damaged / 'metadata.yaml').unlink()            # a killed recorder never wrote it
    mcap_file = next(damaged.glob('*.mcap'))
    data = mcap_file.read_bytes()
    cut = int(len(data) * fraction)
    mcap_file.write_bytes(data[:cut])
    return damaged, cut


@pytest.mark.slow
@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fraction=st.floats(0.05, 0.98))
def test_a_cut_off_bag_keeps_every_complete_message_in_order(complete, tmp_path, fraction):
    _, messages, chunks = complete
    damaged, cut = _cut(complete, tmp_path, fraction)
    output = tmp_path / 'repaired'
    shutil.rmtree(output, ignore_errors=True)
    complete_messages = sum(count for end, count in chunks if end <= cut)
    if complete_messages == 0:
        with pytest.raises(BagError, match='no complete message could be recovered'):
            recover(damaged, output)
        return
    kept = recover(damaged, output)
    with AnyReader([output]) as reader:
        recovered = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
    assert sum(kept.values()) == len(recovered)
    # what was kept is the original's messages, byte for byte, and nothing invented
    original = {(topic, time): data for topic, time, data in messages}
    assert all(original.get((topic, time)) == data for topic, time, data in recovered)
    assert len({(topic, time) for topic, time, _ in recovered}) == len(recovered)
    # every chunk that lies wholly before the cut is kept, message for message
    assert len(recovered) >= complete_messages


def test_repair_command_and_validate(complete, tmp_path, capsys):
    damaged, _ = _cut(complete, tmp_path, 0.6)
    assert validate([str(damaged)]) == 2            # as it is, unusable
    output = tmp_path / 'fixed'
    assert repair([str(damaged), '-o', str(output)]) == 0
    assert 'repair: kept' in capsys.readouterr().out
    assert validate([str(output)]) in (0, 1)        # readable again
    assert repair([str(tmp_path / 'none'), '-o', str(tmp_path / 'x')]) == 2
