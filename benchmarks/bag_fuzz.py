# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Bag fuzzing: damaged bags through every command that reads a bag, seeded and reproducible.

Cases, from one good mcap bag and one good sqlite3 bag:

- every field of ``metadata.yaml`` removed, and retyped to each of :data:`RETYPES` (text, a
  negative, a fraction, null, a list, a mapping, a boolean, a number beyond 64 bits): about
  1300 cases a bag, all of them or a seeded sample;
- the file garbled: cut at random offsets, random bytes flipped, a tag that would build a
  Python object;
- the storage file's bytes flipped in its head (first tenth), body and summary (last tenth),
  and the file cut at random offsets.

Each case runs through ``bag_info``, ``validate``, ``replay`` (as fast as it goes), ``repair`` and
``calibrate``, in this process, each under an alarm (a hang). A case passes when the command
ends with exit 0, 1 or 2, without a traceback, and, with 2, says why on one line. The test
suite runs a small seeded sample (test/test_bag_fuzz.py); the large run is
``python -m benchmarks.bag_fuzz --cases N [--update RELIABILITY.md]``.
"""

import argparse
import contextlib
import copy
from dataclasses import dataclass, field
import io
from pathlib import Path
import random
import shutil
import signal
import sys
import tempfile
import time
import traceback
from typing import Any, Callable, Iterator

import yaml

#: What each field is retyped to.
RETYPES: tuple[Any, ...] = ('x', -1, 1.5, None, [1], {'a': 1}, True, 2 ** 70)
#: Longest a command may take on one damaged bag [s].
HANG_S = 60
#: replay as fast as it goes: no wait for subscribers, bag time at 1000x.
FAST_REPLAY = ('--rate', '1000', '--delay', '0')
ROOT = 'rosbag2_bagfile_information'


class Hang(Exception):
    """A command took longer than :data:`HANG_S`."""


@dataclass
class Case:
    """One damaged bag: what was done, and how to make it from a copy of the good one."""

    label: str
    damage: Callable[[Path], None]


@dataclass
class Outcome:
    """What the commands did with the cases."""

    runs: int = 0
    codes: dict[int, int] = field(default_factory=dict)
    tracebacks: list[str] = field(default_factory=list)
    hangs: list[str] = field(default_factory=list)
    unexplained: list[str] = field(default_factory=list)

    @property
    def clean(self) -> bool:
        """Return whether every run ended as it should."""
        return not (self.tracebacks or self.hangs or self.unexplained)


def _leaf_paths(value: Any, path: tuple = ()) -> Iterator[tuple]:
    """Yield the path of every field of a YAML document (mappings and lists, depth first)."""
    if path:
        yield path
    if isinstance(value, dict):
        for key, inner in value.items():
            yield from _leaf_paths(inner, (*path, key))
    elif isinstance(value, list):
        for index, inner in enumerate(value):
            yield from _leaf_paths(inner, (*path, index))


def _edited(document: Any, path: tuple, change: Callable[[Any, Any], None]) -> Any:
    edited = copy.deepcopy(document)
    parent = edited
    for key in path[:-1]:
        parent = parent[key]
    change(parent, path[-1])
    return edited


def _label(path: tuple) -> str:
    return '.'.join(str(part) if isinstance(part, str) else f'[{part}]' for part in path)


def metadata_cases(text: str, rng: random.Random, garbles: int) -> list[Case]:
    """Return every field removed and retyped, and ``garbles`` garbled files."""
    document = yaml.safe_load(text)
    cases = []

    def writer(content: str) -> Callable[[Path], None]:
        def damage(folder: Path) -> None:
            (folder / 'metadata.yaml').write_text(content)
        return damage

    def edit_writer(path: tuple, change: Callable) -> Callable[[Path], None]:
        # the file is written when the case is run: a bag has about 1300 of these and a run
        # samples a few, and dumping every one first took the test's 2 minutes
        def damage(folder: Path) -> None:
            (folder / 'metadata.yaml').write_text(
                yaml.safe_dump(_edited(document, path, change)))
        return damage

    def remove(parent, key):
        if isinstance(parent, dict):
            del parent[key]
        else:
            parent.pop(key)

    for path in _leaf_paths(document):
        cases.append(Case(f'metadata {_label(path)} removed', edit_writer(path, remove)))
        for value in RETYPES:
            def retype(parent, key, value=value):
                parent[key] = value
            cases.append(Case(f'metadata {_label(path)} = {value!r}', edit_writer(path, retype)))
    for _ in range(garbles):
        kind = rng.choice(('cut', 'flip'))
        if kind == 'cut':
            where = rng.randrange(len(text))
            cases.append(Case(f'metadata cut at byte {where}', writer(text[:where])))
        else:
            data = bytearray(text.encode())
            spots = [rng.randrange(len(data)) for _ in range(rng.randint(1, 4))]
            for spot in spots:
                data[spot] ^= rng.randint(1, 255)
            cases.append(Case(f'metadata bytes flipped at {spots}',
                              lambda folder, data=bytes(data):
                              (folder / 'metadata.yaml').write_bytes(data)))
    cases.append(Case('metadata with a python object tag', writer(
        text.replace(f'{ROOT}:', f'{ROOT}: !!python/object/apply:os.getcwd []\nunused:', 1))))
    return cases


def storage_cases(size: int, rng: random.Random, count: int) -> list[Case]:
    """Return ``count`` damaged storage files: flips in the head, body or summary, and cuts."""
    cases = []
    regions = {'head': (0, size // 10), 'body': (size // 10, size - size // 10),
               'summary': (size - size // 10, size)}
    for _ in range(count):
        kind = rng.choice(('head', 'body', 'summary', 'cut'))
        if kind == 'cut':
            where = rng.randrange(1, size)

            def damage(folder: Path, where=where) -> None:
                storage = _storage(folder)
                storage.write_bytes(storage.read_bytes()[:where])
            cases.append(Case(f'storage cut at byte {where} of {size}', damage))
            continue
        low, high = regions[kind]
        flips = [(rng.randrange(low, max(low + 1, high)), rng.randint(1, 255))
                 for _ in range(rng.randint(1, 8))]

        def flip(folder: Path, flips=flips) -> None:
            storage = _storage(folder)
            data = bytearray(storage.read_bytes())
            for where, mask in flips:
                data[where % len(data)] ^= mask
            storage.write_bytes(bytes(data))
        cases.append(Case(f'storage {kind} bytes flipped at {[w for w, _ in flips]}', flip))
    return cases


def _storage(folder: Path) -> Path:
    return next(path for path in folder.iterdir() if path.suffix in ('.mcap', '.db3'))


def commands() -> list[tuple[str, Callable[[list[str]], int], Callable[[Path, Path], list]]]:
    """Return (name, main, argv of a bag and a scratch folder) of every bag command."""
    from shaker_twin.cli.bag_info import main as bag_info
    from shaker_twin.cli.calibrate import main as calibrate
    from shaker_twin.cli.repair import main as repair
    from shaker_twin.cli.replay import main as replay
    from shaker_twin.cli.validate import main as validate
    return [
        ('bag_info', bag_info, lambda bag, scratch: [bag]),
        ('validate', validate, lambda bag, scratch: [bag]),
        ('replay', replay, lambda bag, scratch: [bag, *FAST_REPLAY]),
        ('repair', repair, lambda bag, scratch: [bag, '-o', scratch / 'repaired']),
        ('calibrate', calibrate, lambda bag, scratch: [bag, '-o', scratch / 'fitted.yaml']),
    ]


def _on_alarm(number, frame):
    raise Hang()


def run_command(name: str, main: Callable[[list[str]], int], argv: list) -> tuple:
    """Run one command in this process; return (exit code, its stderr, a traceback or None)."""
    errors, output = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.alarm(HANG_S)
    try:
        with contextlib.redirect_stderr(errors), contextlib.redirect_stdout(output):
            code = main([str(part) for part in argv])
    except Hang:
        return None, errors.getvalue(), 'hang'
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else 2
    except BaseException:  # noqa: B902 - anything else that escapes a command is the fault
        return None, errors.getvalue(), traceback.format_exc()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    return code, errors.getvalue(), None


def run_cases(good: Path, cases: list[Case], outcome: Outcome,
              only: tuple[str, ...] | None = None) -> Outcome:
    """Run every case through every command (or those named ``only``) and count."""
    for case in cases:
        with tempfile.TemporaryDirectory(prefix='shaker_twin-fuzz-') as folder:
            scratch = Path(folder)
            for name, main, argv in commands():
                if only and name not in only:
                    continue
                bag = scratch / 'bag'
                shutil.rmtree(bag, ignore_errors=True)
                shutil.rmtree(scratch / 'repaired', ignore_errors=True)
                shutil.copytree(good, bag)
                case.damage(bag)
                code, errors, failure = run_command(name, main, argv(bag, scratch))
                outcome.runs += 1
                where = f'{name}: {good.name}: {case.label}'
                if failure == 'hang':
                    outcome.hangs.append(where)
                elif failure:
                    outcome.tracebacks.append(f'{where}\n{failure}')
                else:
                    outcome.codes[code] = outcome.codes.get(code, 0) + 1
                    said = [line for line in errors.splitlines()
                            if line.startswith(f'{name}: error: ')]
                    if code not in (0, 1, 2) or (code == 2 and len(said) != 1):
                        outcome.unexplained.append(f'{where}: exit {code}: {errors!r}')
    return outcome


def good_bags(folder: Path) -> list[Path]:
    """Write a short rig bag in each storage (the twin's outputs too) into ``folder``."""
    from shaker_twin.cli.rig_sim import main as rig_sim
    bags = []
    for storage in ('mcap', 'sqlite3'):
        bag = folder / storage
        with contextlib.redirect_stdout(io.StringIO()):
            if rig_sim(['-o', str(bag), '--duration', '1.2', '--with-twin',
                        '--storage', storage]) != 0:
                raise RuntimeError(f'rig_sim could not write the {storage} bag')
        bags.append(bag)
    return bags


def fuzz(seed: int, garbles: int, storage_count: int, field_cases: int,
         only: tuple[str, ...] | None = None) -> Outcome:
    """Run the fuzzer (module doc) with ``seed``.

    ``field_cases``: how many of the removed and retyped fields to take per bag (a seeded
    sample; 0: every one, about 1300 a bag).
    """
    rng = random.Random(seed)
    outcome = Outcome()
    with tempfile.TemporaryDirectory(prefix='shaker_twin-fuzz-good-') as folder:
        for good in good_bags(Path(folder)):
            every = metadata_cases((good / 'metadata.yaml').read_text(), rng, garbles)
            fields, garbled = every[:len(every) - garbles - 1], every[len(every) - garbles - 1:]
            if field_cases:
                fields = rng.sample(fields, min(len(fields), field_cases))
            cases = fields + garbled
            cases += storage_cases(_storage(good).stat().st_size, rng, storage_count)
            run_cases(good, cases, outcome, only)
    return outcome


def main() -> int:
    """Run the large fuzzing run; print (and with --update write) its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--garbles', type=int, default=40,
                        help='garbled metadata files per bag (default 40)')
    parser.add_argument('--storage-cases', type=int, default=60,
                        help='damaged storage files per bag (default 60)')
    parser.add_argument('--field-cases', type=int, default=300,
                        help='removed or retyped metadata fields per bag, a seeded sample '
                        '(default 300; 0: all, about 1300)')
    parser.add_argument('--update', type=Path, metavar='RELIABILITY.md')
    args = parser.parse_args()
    started = time.monotonic()
    outcome = fuzz(args.seed, args.garbles, args.storage_cases, args.field_cases)
    elapsed = time.monotonic() - started
    taken = 'every field' if not args.field_cases else f'{args.field_cases} fields (of about 1300)'
    lines = [f'{outcome.runs} command runs on damaged bags (seed {args.seed}; per bag, {taken} '
             f'of metadata.yaml removed or retyped ({len(RETYPES)} ways), '
             f'{args.garbles} garbled metadata files, one with a Python tag, and '
             f'{args.storage_cases} damaged storage '
             f'files per bag; bag_info, validate, replay, repair and calibrate each): '
             f'{len(outcome.tracebacks)} tracebacks, {len(outcome.hangs)} hangs, '
             f'{len(outcome.unexplained)} exits without a one-line reason; exit codes '
             + ', '.join(f'{code}: {count}' for code, count in sorted(outcome.codes.items()))
             + f'. {elapsed:.0f} s.',
             '', 'Reproduce: `python -m benchmarks.bag_fuzz --seed '
             f'{args.seed} --update RELIABILITY.md`']
    for failure in outcome.tracebacks + outcome.hangs + outcome.unexplained:
        print(failure, file=sys.stderr)
    print('\n'.join(lines))
    if args.update:
        from benchmarks.report import update_section
        update_section(args.update, 'bag-fuzz', ['## Damaged bags (fuzzing)', '', *lines])
    return 0 if outcome.clean else 1


if __name__ == '__main__':
    sys.exit(main())
