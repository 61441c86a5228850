# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Damaged metadata.yaml fields named in one line, and a small seeded run of the bag fuzzer
(benchmarks/bag_fuzz.py; the large run's figures are in RELIABILITY.md)."""

import random
import shutil

import pytest
import yaml

from benchmarks.bag_fuzz import commands, fuzz, metadata_cases, run_command
from shaker_twin.cli.replay import main as replay
from shaker_twin.cli.rig_sim import main as rig_sim
from shaker_twin.cli.validate import main as validate

FAST_REPLAY = ('--rate', '1000', '--delay', '0')
INFO = 'rosbag2_bagfile_information'


@pytest.fixture(scope='module')
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp('good') / 'bag'
    assert rig_sim(['-o', str(path), '--duration', '1.0']) == 0
    return path


def _edited(good, tmp_path, change):
    bag = tmp_path / 'edited'
    shutil.copytree(good, bag)
    document = yaml.safe_load((bag / 'metadata.yaml').read_text())
    change(document[INFO])
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(document))
    return bag


@pytest.mark.parametrize('change, says', [
    # the report of the issue: a message_count that is not a number ended in a TypeError
    (lambda info: info.update(message_count='many'),
     f"{INFO}.message_count must be a whole number, got 'many'"),
    (lambda info: info['topics_with_message_count'][1].update(message_count=[3]),
     f'{INFO}.topics_with_message_count[1].message_count must be a whole number, got [3]'),
    (lambda info: info['topics_with_message_count'][0]['topic_metadata'].update(name=7),
     f'{INFO}.topics_with_message_count[0].topic_metadata.name must be text, got 7'),
    (lambda info: info['duration'].pop('nanoseconds'), f'{INFO}.duration.nanoseconds is missing'),
    (lambda info: info.update(version=True), f'{INFO}.version must be a whole number, got True'),
    (lambda info: info.update(version=12), f'{INFO}.version is 12; the tools read rosbag2 '
     'metadata versions 1 to 9'),
    (lambda info: info.update(storage_identifier='bagz'),
     f"{INFO}.storage_identifier is 'bagz'; the tools read mcap and sqlite3"),
    (lambda info: info.update(compression_mode=3), f'{INFO}.compression_mode must be text'),
    (lambda info: info.update(message_count=info['message_count'] + 1),
     'but its topics_with_message_count sum to'),
    (lambda info: info['files'][0].update(starting_time='now'),
     f"{INFO}.files[0].starting_time must be a mapping, got 'now'"),
    (lambda info: info.update(custom_data=[1]), f'{INFO}.custom_data must be a mapping of text'),
    (lambda info: info.update(relative_file_paths='b.mcap'),
     f"{INFO}.relative_file_paths must be a list, got 'b.mcap'"),
    # found by the fuzzer: a QoS offer's depth that is not a number ended replay in a TypeError
    (lambda info: info['topics_with_message_count'][0]['topic_metadata'][
        'offered_qos_profiles'][0].update(depth='x'),
     f'{INFO}.topics_with_message_count[0].topic_metadata.offered_qos_profiles[0].depth must '
     "be a whole number, got 'x'"),
    (lambda info: info['topics_with_message_count'][0]['topic_metadata'][
        'offered_qos_profiles'][0].update(deadline=None),
     'offered_qos_profiles[0].deadline must be a mapping, got None'),
])
def test_a_wrong_metadata_field_is_named_in_one_line(good, tmp_path, change, says):
    bag = _edited(good, tmp_path, change)
    for name, main, argv in (('validate', validate, [bag]),
                             ('replay', replay, [bag, *FAST_REPLAY])):
        code, errors, failure = run_command(name, main, argv)
        assert failure is None, failure
        assert code == 2 and errors.count('\n') == 1, errors
        assert errors.startswith(f'{name}: error: {bag}/metadata.yaml: ') and says in errors, \
            errors


def test_a_tag_that_would_build_a_python_object_is_refused(good, tmp_path):
    text = (good / 'metadata.yaml').read_text()
    case = next(case for case in metadata_cases(text, random.Random(0), 0)
                if 'python object' in case.label)
    bag = tmp_path / 'tagged'
    shutil.copytree(good, bag)
    case.damage(bag)
    assert '!!python/object/apply:os.getcwd' in (bag / 'metadata.yaml').read_text()
    code, errors, failure = run_command('validate', validate, [bag])
    assert failure is None and code == 2
    assert 'not plain YAML' in errors and "a bag's metadata never builds objects" in errors


def test_yaml_that_does_not_parse_says_where(good, tmp_path):
    bag = tmp_path / 'broken'
    shutil.copytree(good, bag)
    (bag / 'metadata.yaml').write_text(f'{INFO}:\n  version: 9\n  files: [\n')
    code, errors, failure = run_command('validate', validate, [bag])
    assert failure is None and code == 2
    assert f'{bag}/metadata.yaml: not readable YAML at line 4, column 1' in errors, errors


@pytest.mark.parametrize('seed', [3])
def test_a_seeded_sample_of_damaged_bags_through_every_command(seed):
    outcome = fuzz(seed, garbles=3, storage_count=3, field_cases=6)
    # 2 bags x (6 fields + 3 garbled + 1 tagged metadata + 3 storage cases) x every command
    # (bag_info, validate, replay, repair, calibrate)
    assert len(commands()) == 5
    assert outcome.runs == 2 * (6 + 3 + 1 + 3) * len(commands())
    assert outcome.clean, '\n\n'.join(outcome.tracebacks + outcome.hangs + outcome.unexplained)
    assert outcome.codes.get(2, 0) >= outcome.runs // 2   # most of them refused, in one line


def test_a_message_stamped_outside_the_bags_span_is_damage_not_a_wait(good, tmp_path):
    # found by the fuzzer: a flipped byte in a stamp put a message years ahead, and replay
    # waited for it (a hang); here metadata.yaml says the bag lasts 1 us
    bag = _edited(good, tmp_path, lambda info: info['duration'].update(nanoseconds=1000))
    for name, main, argv in (('validate', validate, [bag]),
                             ('replay', replay, [bag, *FAST_REPLAY])):
        code, errors, failure = run_command(name, main, argv)
        assert failure is None, failure
        assert code == 2 and 'the bag is corrupt: a message on /' in errors, errors
        assert 'outside the 1.001e-06 s that metadata.yaml gives' in errors, errors
