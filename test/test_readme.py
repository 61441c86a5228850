# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The README and the docs say what the code does: their tables, example and commands."""

from pathlib import Path
import re

from shaker_twin.model.mechanism.geometry import GEOMETRY_PARAMETERS

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / 'README.md').read_text(encoding='utf-8')
#: The README and every page of docs/: where the tables stand.
DOCS = README + ''.join(page.read_text(encoding='utf-8')
                        for page in sorted((ROOT / 'docs').glob('*.md')))


def _blocks(language):
    return re.findall(rf'```{language}\n(.*?)```', README, flags=re.DOTALL)


def test_readme_starts_with_the_two_set_up_commands_and_ci_runs_the_second():
    first_block = _blocks('sh')[0].strip().splitlines()
    assert README.index('```sh') < README.index('\n## ')
    assert len(first_block) == 2
    assert first_block[1] in (ROOT / '.ci' / 'run').read_text(encoding='utf-8')


def test_geometry_table_is_the_schema():
    rows = re.findall(r'^\| `(geometry\.\w+)` \| ([^|]+) \| ([^|]+) \| ([^|]+) \|$', DOCS,
                      flags=re.MULTILINE)
    assert [(n, d.strip(), u.strip(), m.strip()) for n, d, u, m in rows] == [
        (s.name, str(s.default), s.unit or '-', s.description) for s in GEOMETRY_PARAMETERS]


def test_python_example_runs_and_says_what_it_prints():
    namespace = {}
    exec(_blocks('python')[0], namespace)  # noqa: S102 - the README's own example
    peak = namespace['figures']['upper'].peak_acceleration_g
    assert (round(peak[0], 2), round(peak[1], 2)) == (2.89, 1.38)


def _node_row(spec):
    if spec.minimum is None and spec.maximum is None:
        bounds = ''
    elif spec.maximum is None:
        bounds = f'>= {spec.minimum:g}'
    else:
        bounds = f'{spec.minimum:g}..{spec.maximum:g}'
    return (f'| `{spec.name}` | {spec.default} | {spec.unit or "-"} | {bounds} | '
            f'{"no" if spec.read_only else "yes"} | {spec.description} |')


def test_node_parameter_tables_are_the_schemas():
    from shaker_twin.model.material.properties import DECK_PARAMETERS, MATERIAL_PARAMETERS
    from shaker_twin.model.mechanism.speed_law import DRIVE_PARAMETERS
    from shaker_twin.model.drive.loads import DYNAMICS_PARAMETERS
    from shaker_twin.model.mechanism.geometry import TRAY_PARAMETERS, TRAYS
    from shaker_twin.model.monitoring.limits import LIMIT_PARAMETERS
    from shaker_twin.parameters.registry import FOXGLOVE_PARAMETERS, KINEMATICS_PARAMETERS
    # the trays' bands are in the band table (test_band_table_is_the_default_bands)
    bands = [s for s in LIMIT_PARAMETERS if s.name.split('.')[:2] in
             [['limits', tray] for tray in TRAYS]]
    documented = [s for s in (*DRIVE_PARAMETERS, *KINEMATICS_PARAMETERS, *TRAY_PARAMETERS,
                              *DYNAMICS_PARAMETERS, *MATERIAL_PARAMETERS, *DECK_PARAMETERS,
                              *LIMIT_PARAMETERS, *FOXGLOVE_PARAMETERS)
                  if s not in bands]
    missing = [_node_row(s) for s in documented if _node_row(s) not in DOCS]
    assert not missing, '\n'.join(missing)


def test_band_table_is_the_default_bands():
    from shaker_twin.model.monitoring.limits import DEFAULT_BANDS
    for tray, quantities in DEFAULT_BANDS.items():
        h, v = quantities['horizontal_g'], quantities['vertical_g']
        throw = quantities.get('throw_number', {}).get('warn_min')
        row = (f'| {tray} | {h["warn_max"]} / {h["error_max"]} | {v["warn_max"]} / '
               f'{v["error_max"]} | {"-" if throw is None else throw} |')
        assert row in DOCS, row


def test_the_version_is_the_same_in_setup_py_package_xml_the_package_and_the_changelog():
    import xml.etree.ElementTree as ElementTree
    import shaker_twin
    in_setup = re.search(r"version='([^']+)'", (ROOT / 'setup.py').read_text()).group(1)
    in_xml = ElementTree.parse(ROOT / 'package.xml').getroot().findtext('version')
    changelog = (ROOT / 'CHANGELOG.rst').read_text(encoding='utf-8')
    latest = re.findall(r'^(\d+\.\d+\.\d+)$', changelog, flags=re.MULTILINE)[-1]
    assert in_setup == in_xml == shaker_twin.__version__ == latest


def test_the_readme_is_short_and_links_every_page_of_the_docs():
    assert len(README.encode('utf-8')) < 9000
    for page in sorted((ROOT / 'docs').glob('*.md')):
        assert f'(docs/{page.name})' in README, page.name


def test_the_docs_link_only_to_files_in_the_repository():
    # users never see the project's design folder: what they need is in docs/
    pages = [ROOT / 'README.md', ROOT / 'RELIABILITY.md', ROOT / 'BENCHMARKS.md',
             *sorted((ROOT / 'docs').glob('*.md'))]
    for page in pages:
        text = page.read_text(encoding='utf-8')
        assert '../shared' not in text, page.name
        for target in re.findall(r'\]\(([^)#]+)(?:#[^)]*)?\)', text):
            if target.startswith(('http://', 'https://', 'mailto:')):
                continue
            assert (page.parent / target).exists(), (page.name, target)
