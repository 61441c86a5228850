# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The README says what the code does: its table, its example and its commands."""

from pathlib import Path
import re

from shaker_twin.model.geometry import GEOMETRY_PARAMETERS

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / 'README.md').read_text(encoding='utf-8')


def _blocks(language):
    return re.findall(rf'```{language}\n(.*?)```', README, flags=re.DOTALL)


def test_readme_starts_with_the_two_set_up_commands_and_ci_runs_the_second():
    first_block = _blocks('sh')[0].strip().splitlines()
    assert README.index('```sh') < README.index('\n## ')
    assert len(first_block) == 2
    assert first_block[1] in (ROOT / '.ci' / 'run').read_text(encoding='utf-8')


def test_geometry_table_is_the_schema():
    rows = re.findall(r'^\| `(geometry\.\w+)` \| ([^|]+) \| ([^|]+) \| ([^|]+) \|$', README,
                      flags=re.MULTILINE)
    assert [(n, d.strip(), u.strip(), m.strip()) for n, d, u, m in rows] == [
        (s.name, str(s.default), s.unit or '-', s.description) for s in GEOMETRY_PARAMETERS]


def test_python_example_runs_and_says_what_it_prints():
    namespace = {}
    exec(_blocks('python')[0], namespace)  # noqa: S102 - the README's own example
    peak = namespace['figures']['upper'].peak_acceleration_g
    assert (round(peak[0], 2), round(peak[1], 2)) == (2.89, 1.38)
