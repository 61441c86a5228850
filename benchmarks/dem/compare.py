# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The model beside the DEM: ``python -m benchmarks.dem.compare [--plots DIR] [--json FILE]``.

Reads ``benchmarks/dem/results/`` (written by ``benchmarks.dem.run``) and prints, as Markdown
tables (docs/material.md holds them):

- conveying: each tray's bed speed in DEM (one layer, and a bed four spheres deep) beside the
  model's (the point mass on the same computed motion, the same friction);
- screening: per class, the fraction passed after 1, 2 and 3 s on the deck in DEM (a batch on
  the screen: a strip of bed followed along the deck) beside the model's, for the same load;
- the product split of a cascade built from each deck's passage at 3 s, DEM beside model;
- the contact law's own share: a thrown layer in DEM with the linear viscoelastic contact and
  with Hertz-Mindlin, the same material otherwise, beside the model;
- the blinding alone: fines on the rod deck under a layer of one oversize class, DEM beside
  the model, each against the fines alone;
- what each costs: DEM's wall time per simulated second and per case, the model's per case.
"""

import argparse
import itertools
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

from benchmarks.dem.cases import (CONTACT_CHECK_SUFFIX, CONVEYING_SIZE, MATERIALS,
                                  ROLLING_MATERIALS, SCREENS)
from shaker_twin.model.material.calibration import speed_residual
from shaker_twin.model.material.flow import (deck_conveying, DeckConveying, layer_share,
                                             MaterialFlow)
from shaker_twin.model.material.prediction import tray_motions
from shaker_twin.model.material.properties import Deck, Material, MATERIAL_PARAMETERS, Screen
from shaker_twin.model.material.screening import size_at
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage

RESULTS = Path(__file__).resolve().parent / 'results'
#: The times on the screen the passage is compared at [s].
CHECKPOINTS = (1.0, 2.0, 3.0)
#: A random packing's solid fraction: the DEM bed's bulk density over the particle density.
SOLID_FRACTION = 0.6


def _load(name: str) -> dict | None:
    path = RESULTS / f'{name}.json'
    if not path.exists():
        return None
    data = json.loads(path.read_text(encoding='utf-8'))
    return None if data.get('placeholder') else data


def _material(name: str):
    return next(material for material in (*MATERIALS, *ROLLING_MATERIALS)
                if material.name == name)


def is_held_out(row: dict) -> bool:
    """Return whether a run is held out of every fit: all of 10 Hz, and the pellets entirely.

    The coefficients (the layer's rolling hindrance, the blinding) are fitted on the other runs and
    judged on these, which they never saw: a frequency between the fitted ones, and a
    material none of the fits had.
    """
    return row['frequency_hz'] == 10.0 or row['material'] == 'pellets'


def effective_restitution(material) -> float:
    """Return a DEM material's restitution as its drop test measured it (else the set one)."""
    drop = _load(f'drop-{material.name}')
    if drop and drop.get('effective_restitution') is not None:
        return float(drop['effective_restitution'])
    return material.restitution


def model_material(material) -> dict:
    """Return the model's material coefficients for a DEM material (its rolling and bounce).

    Rotation blocked is a rolling resistance at the friction (the particle never rolls); the
    restitution is the drop test's.
    """
    rolling = material.friction if material.rolling_friction is None \
        else material.rolling_friction
    return {'friction': material.friction, 'rolling_friction': rolling,
            'restitution': effective_restitution(material)}


def _layer_and_bed(motions, frequency: float, coefficients: dict,
                   layer_hindrance: float | None = None) -> tuple[dict, dict]:
    """Return a layer's and a bed's conveying figures for a DEM material at ``frequency``."""
    return tuple(deck_conveying(motions, [frequency], coefficients['friction'],
                                rolling_friction=coefficients['rolling_friction'],
                                restitution=coefficients['restitution'], bed=deep,
                                hindrance=layer_hindrance) for deep in (False, True))


def conveying_rows(motions, layer_hindrance: float | None = None,
                   materials=(*MATERIALS, *ROLLING_MATERIALS)) -> list[dict]:
    """Return a row per DEM conveying run: DEM speed (with its halves' spread) and the model's.

    The model is what the package predicts for that bed, with the DEM material's friction,
    rolling resistance and drop-test restitution: one sphere deep, the layer's figures; four
    deep, the layer's and the bed's blended by a layer's share of the DEM bed's depth, as the
    flow model blends them (:func:`~shaker_twin.model.material.flow.layer_share`). A
    ``layer_hindrance`` replaces the package's fitted one (for the fit itself).
    """
    rows = []
    for material in materials:
        coefficients = model_material(material)
        for frequency in (8.0, 10.0, 12.0):
            started = time.perf_counter()
            layer, bed = _layer_and_bed(motions, frequency, coefficients, layer_hindrance)
            model_seconds = time.perf_counter() - started
            for layers in (1, 4):
                for tray in TRAYS:
                    result = _load(f'conveying-{tray}-{frequency:g}hz-{material.name}-'
                                   f'{layers}layer')
                    if result is None:
                        continue
                    blocks = np.asarray(result['block_speeds_m_s'], dtype=float)
                    half = len(blocks) // 2
                    depth = float(np.mean(result['block_depths_m']))
                    share = 1.0 if layers == 1 else float(layer_share(depth, CONVEYING_SIZE))
                    model = layer[tray].blend(bed[tray], share)
                    row = {
                        'material': material.name, 'frequency_hz': frequency, 'tray': tray,
                        'layers': layers, 'spheres': result['spheres'],
                        'rolling': 'blocked' if material.rolling_friction is None
                        else f'{material.rolling_friction:g}',
                        'dem_speed_m_s': float(blocks.mean()),
                        'dem_halves_m_s': [float(blocks[:half].mean()),
                                           float(blocks[half:].mean())],
                        'dem_bed_depth_m': depth, 'layer_share': share,
                        'model_speed_m_s': float(model.speed[0]),
                        'largest_sphere_speed_m_s': result['largest_sphere_speed_m_s'],
                        'dem_wall_s': result['wall_s'], 'dem_simulated_s': result['simulated_s'],
                        'model_s': model_seconds}
                    row['split'] = 'held out' if is_held_out(row) else 'fit'
                    # a run whose halves disagree by more than the goal's tolerance has not
                    # settled: DEM itself does not know its speed to the goal
                    row['settled'] = bool(abs(speed_residual(*row['dem_halves_m_s'])) <= 1.0)
                    row['within_goal'] = bool(abs(speed_residual(
                        row['model_speed_m_s'], row['dem_speed_m_s'])) <= 1.0)
                    rows.append(row)
    return rows


def fit_layer_hindrance(motions, grid=np.linspace(0.0, 1.0, 41)) -> float:
    """Return the layer's rolling hindrance that fits the training runs best.

    Least squares of the conveying goal's residual (:func:`~shaker_twin.model.material.
    calibration.speed_residual`) over the one-layer runs that are not held out and whose
    spheres roll (a blocked run does not depend on it), one grid value at a time. The bed has
    no fitted coefficient (:data:`~shaker_twin.model.material.conveying.BED_CARRIED_EXPONENT`).
    """
    costs = []
    for value in grid:
        rows = conveying_rows(motions, value, ROLLING_MATERIALS)
        costs.append(sum(speed_residual(row['model_speed_m_s'], row['dem_speed_m_s']) ** 2
                         for row in rows if row['layers'] == 1 and row['split'] == 'fit'))
    return float(grid[int(np.argmin(costs))])


def _dem_passed(result: dict, seconds: float) -> np.ndarray:
    counts = np.asarray(result['counts'], dtype=float)
    passed = np.zeros(len(counts))
    for at, index, _travel in result['passages']:
        if at <= seconds:
            passed[int(index)] += 1
    return passed / counts


def _default(name: str) -> float:
    return float(next(spec.default for spec in MATERIAL_PARAMETERS if spec.name == name))


def _kinetics(blinding: float | None, percolation_time: float | None,
              stratification: float | None) -> tuple[float, float, float]:
    # the package's defaults where a fit does not give its own
    return (_default('material.blinding') if blinding is None else blinding,
            _default('material.percolation_time') if percolation_time is None
            else percolation_time,
            _default('material.stratification') if stratification is None else stratification)


def _batch_passage(motions, result: dict, material, frequency: float, motion_tray: str,
                   screen: dict, kinetics: tuple[float, float, float]) -> dict:
    """Return the model's figures for a DEM batch: its speed and passage per class over time.

    The batch's bed moves as a layer's and a bed's figures blended by a layer's share of the
    DEM bed's depth (the same for a material that neither rolls nor bounces), on
    ``motion_tray``'s motion at ``frequency`` [Hz], over ``screen``. It is a strip of bed of the
    DEM's mass per deck length, followed along the deck: the same as a feed of (mass per
    length) x speed onto a deck as long as the strip has travelled.
    """
    blinding, percolation_time, stratification = kinetics
    coefficients = model_material(material)
    sizes = np.asarray(result['sizes'])
    counts = np.asarray(result['counts'], dtype=float)
    masses = counts * material.density * math.pi / 6.0 * sizes ** 3
    case = _case(result)
    started = time.perf_counter()
    layer, bed = _layer_and_bed(motions, frequency, coefficients)
    depth = float(np.mean(result['block_depths_m']))
    mean_size = float(masses @ sizes / masses.sum())
    conveying = {name: layer[name].blend(bed[name], layer_share(depth, mean_size))
                 for name in TRAYS}
    speed = float(conveying[motion_tray].speed[0])
    width = case['deck']['cell_width'] if case else 0.05
    length = case['deck']['cell_length'] if case else 0.08
    dem_material = Material(sizes, masses / masses.sum(), material.density,
                            material.density * SOLID_FRACTION, material.friction,
                            rolling_friction=coefficients['rolling_friction'],
                            restitution=coefficients['restitution'],
                            blinding=blinding, percolation_time=percolation_time,
                            stratification=stratification)
    feed = masses.sum() / length * speed
    one = {name: DeckConveying(*(np.atleast_1d(getattr(conveying[motion_tray], key))
                                 for key in ('speed', 'landings', 'sliding',
                                             'peak_tangential_g')))
           for name in TRAYS}
    passed = {}
    for seconds in CHECKPOINTS:
        decks = {name: Deck(max(speed * seconds, 1e-3), width,
                            Screen(screen['kind'], screen['aperture'], screen['open_area'])
                            if name == 'upper' else Screen('none', 0.0, 0.0))
                 for name in TRAYS}
        flow = MaterialFlow(dem_material, decks).steady(np.array([feed]), one)
        passed[seconds] = flow.trays['upper'].partition[0]
    return {'speed': speed, 'passed': passed, 'masses': masses,
            'seconds': time.perf_counter() - started}


def _case(result: dict) -> dict | None:
    path = RESULTS.parent / 'cases' / f'{result["case"]}.json'
    return json.loads(path.read_text(encoding='utf-8')) if path.exists() else None


def screening_rows(motions, blinding: float | None = None,
                   percolation_time: float | None = None,
                   stratification: float | None = None) -> list[dict]:
    """Return a row per DEM screening run: per class, DEM's and the model's passage over time.

    ``blinding``, ``percolation_time`` and ``stratification`` replace the package's defaults
    of ``material.blinding``, ``material.percolation_time`` and ``material.stratification``
    (for their fit).
    """
    kinetics = _kinetics(blinding, percolation_time, stratification)
    rows = []
    for tray, screen in SCREENS.items():
        for material in (*MATERIALS, *ROLLING_MATERIALS):
            for frequency in (8.0, 10.0, 12.0):
                result = _load(f'screening-{tray}-{frequency:g}hz-{material.name}')
                if result is None:
                    continue
                sizes = np.asarray(result['sizes'])
                model = _batch_passage(motions, result, material, frequency, tray, screen,
                                       kinetics)
                rows.append({
                    'split': 'held out' if is_held_out({'frequency_hz': frequency,
                                                        'material': material.name})
                    else 'fit',
                    'tray': tray, 'screen': screen, 'material': material.name,
                    'rolling': 'blocked' if material.rolling_friction is None
                    else f'{material.rolling_friction:g}',
                    'frequency_hz': frequency, 'sizes_m': sizes.tolist(),
                    'spheres': result['spheres'],
                    'dem_speed_m_s': float(np.mean(result['block_speeds_m_s'])),
                    'model_speed_m_s': model['speed'],
                    'dem_bed_depth_m': float(np.mean(result['block_depths_m'])),
                    'dem_passed': {f'{s:g}': _dem_passed(result, s).tolist()
                                   for s in CHECKPOINTS},
                    'model_passed': {f'{s:g}': model['passed'][s].tolist()
                                     for s in CHECKPOINTS},
                    'dem_d50_m': size_at(_dem_passed(result, CHECKPOINTS[-1]), sizes, 0.5),
                    'model_d50_m': size_at(model['passed'][CHECKPOINTS[-1]], sizes, 0.5),
                    'largest_sphere_speed_m_s': result['largest_sphere_speed_m_s'],
                    'dem_wall_s': result['wall_s'], 'dem_simulated_s': result['simulated_s'],
                    'model_s': model['seconds'], 'class_masses_kg': model['masses'].tolist()})
    return rows


def blinding_rows(motions, blinding: float | None = None,
                  percolation_time: float | None = None,
                  stratification: float | None = None) -> list[dict]:
    """Return a row per blinding run: the fines' passage over time under the oversize.

    DEM's and the model's, each beside the same tray's fines alone at that frequency (the
    series' reference), so the ratio is what the oversize takes: the blinding (and the
    crowding) alone. No fit sees these runs: every one is held out.
    """
    from benchmarks.dem.cases import (BLINDING_FINES_SIZES, BLINDING_FREQUENCIES,
                                      BLINDING_RUNS, BLINDING_TRAYS, blinding_case_name)
    kinetics = _kinetics(blinding, percolation_time, stratification)
    screen = SCREENS['upper']
    fines = len(BLINDING_FINES_SIZES)
    rows = []
    for material in MATERIALS[:1]:
        for frequency in BLINDING_FREQUENCIES:
            for tray in BLINDING_TRAYS:
                reference = None
                for oversize, layers in BLINDING_RUNS:
                    result = _load(blinding_case_name(tray, frequency, material.name,
                                                      oversize, layers))
                    if result is None:
                        continue
                    model = _batch_passage(motions, result, material, frequency, tray, screen,
                                           kinetics)
                    row = {'split': 'held out', 'tray': tray, 'material': material.name,
                           'frequency_hz': frequency,
                           'oversize_m': oversize,
                           'oversize_to_gap': None if oversize is None
                           else oversize / screen['aperture'],
                           'layers': layers, 'spheres': result['spheres'],
                           'fines_m': list(BLINDING_FINES_SIZES),
                           'dem_bed_depth_m': float(np.mean(result['block_depths_m'])),
                           'dem_speed_m_s': float(np.mean(result['block_speeds_m_s'])),
                           'model_speed_m_s': model['speed'],
                           'dem_passed': {f'{s:g}': _dem_passed(result, s)[:fines].tolist()
                                          for s in CHECKPOINTS},
                           'model_passed': {f'{s:g}': model['passed'][s][:fines].tolist()
                                            for s in CHECKPOINTS},
                           'dem_wall_s': result['wall_s']}
                    if oversize is None:
                        reference = row
                    elif reference is not None:
                        row['reference'] = {'dem_passed': reference['dem_passed'],
                                            'model_passed': reference['model_passed']}
                    rows.append(row)
    return rows


def _mm(size: float | None) -> str:
    return '-' if size is None else f'{size * 1000:.2f}'


def d50_ratio(row: dict) -> float | None:
    """Return a screening run's cut size d50 at 3 s, the model's over DEM's (None: no cut)."""
    if row['dem_d50_m'] is None or row['model_d50_m'] is None:
        return None
    return row['model_d50_m'] / row['dem_d50_m']


def screening_miss(row: dict) -> np.ndarray:
    """Return a screening run's misses: model minus DEM passed, per class and time."""
    return np.array([np.subtract(row['model_passed'][at], row['dem_passed'][at])
                     for at in row['dem_passed']])


#: The grid the screening kinetics are fitted on: blinding, percolation time [s], stratification.
KINETICS_GRID = ((0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0),
                 (0.0, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4),
                 (0.0, 0.2, 0.4, 0.6, 0.8, 1.0))


def kinetics_cost(motions, blinding: float, percolation_time: float,
                  stratification: float) -> float:
    """Return the training screening runs' sum of squared misses with these kinetics."""
    rows = screening_rows(motions, float(blinding), float(percolation_time),
                          float(stratification))
    return sum(float(np.sum(screening_miss(row) ** 2)) for row in rows if row['split'] == 'fit')


def fit_kinetics(motions, grid=KINETICS_GRID) -> tuple[float, float, float]:
    """Return the blinding, percolation time and stratification that fit the training runs.

    Least squares of every class's passed share at every time, over the whole grid.
    """
    costs = {point: kinetics_cost(motions, *point) for point in itertools.product(*grid)}
    return min(costs, key=costs.get)


def product_rows(screening: list[dict]) -> list[dict]:
    """Return the products of a rod deck over a hole deck, each deck's passage at 3 s.

    The classes differ between the decks' runs; the cascade follows the hole deck's classes
    (the finer), taking the rod deck's passage of each at its size (interpolated).
    """
    rows = []
    by_key = {(row['tray'], row['material'], row['frequency_hz']): row for row in screening}
    for material in (*MATERIALS, *ROLLING_MATERIALS):
        for frequency in (10.0, 12.0):
            upper = by_key.get(('upper', material.name, frequency))
            lower_deck = by_key.get(('intermediate', material.name, frequency))
            if upper is None or lower_deck is None:
                continue
            sizes = np.asarray(lower_deck['sizes_m'])
            masses = np.asarray(lower_deck['class_masses_kg'])
            result = {'material': material.name, 'frequency_hz': frequency}
            for source in ('dem', 'model'):
                through_upper = np.interp(sizes, upper['sizes_m'], upper[f'{source}_passed']['3'])
                through_holes = np.asarray(lower_deck[f'{source}_passed']['3'])
                result[source] = {
                    'upper': float(np.sum(masses * (1 - through_upper))),
                    'intermediate': float(np.sum(masses * through_upper * (1 - through_holes))),
                    'lower': float(np.sum(masses * through_upper * through_holes))}
            rows.append(result)
    return rows


def capacity_rows() -> list[dict]:
    """Return each screen's capacity, the model's beside the VSMA method's, at 10 Hz.

    The package's set-up and material (its rod decks), and the paper's machine with a hole deck
    on the intermediate tray (4.5 mm holes). The model's capacity is the feed to the deck at
    which its undersize recovery has fallen by 5 %; the method's the feed to the deck it
    passes at 95 % efficiency (shaker_twin.model.material.vsma), as the range of its shape
    factor.
    """
    from shaker_twin.model.material.vsma import vsma_capacity
    from shaker_twin.parameters.machine import material_model
    rows = []
    set_ups = (('rod decks', {}), ('hole deck below', {
        'trays.intermediate.screen.kind': 'round', 'trays.intermediate.screen.aperture': 0.0045,
        'trays.intermediate.screen.open_area': 0.4}))
    for label, overrides in set_ups:
        for kinetics in ('fitted', 'none'):
            changes = dict(overrides)
            if kinetics == 'none':
                changes.update({'material.blinding': 0.0, 'material.percolation_time': 0.0,
                                'material.stratification': 0.0})
            model = material_model(None, overrides=changes)
            feed = 0.02
            prediction = model.predict([10.0], feed)
            for position, tray in enumerate(('upper', 'intermediate'), start=1):
                if label == 'hole deck below' and tray == 'upper':
                    continue
                arriving = prediction.flow.trays[tray].rate_in[0]
                method = vsma_capacity(model.decks[tray], model.material, arriving, position)
                capacity = prediction.capacities[tray][0]
                if method is None or capacity is None:
                    continue
                deck_capacity = capacity * float(arriving.sum()) / feed
                screen = model.decks[tray].screen
                rows.append({'set_up': label, 'kinetics': kinetics, 'tray': tray,
                             'screen': f'{screen.kind} {screen.aperture * 1000:g} mm',
                             'model_kg_s': deck_capacity, 'vsma_low_kg_s': method.feed_low,
                             'vsma_high_kg_s': method.feed_high,
                             'ratio_low': deck_capacity / method.feed_high,
                             'ratio_high': deck_capacity / method.feed_low,
                             'factors': method.factors})
    return rows


def contact_rows(motions) -> list[dict]:
    """Return the contact-law check's rows: a thrown layer's DEM speed under both contact laws.

    Rotation blocked, one layer on the upper tray: the check's linear viscoelastic contact
    (ViscElMat) beside Hertz-Mindlin (the rotation-free runs' contact), with the same friction,
    restitution, size and density, and the model's speed with the material's drop-test
    restitution. Rows only where both runs are stored.
    """
    rows = []
    for material in MATERIALS:
        coefficients = model_material(material)
        for frequency in (8.0, 10.0, 12.0):
            name = f'conveying-upper-{frequency:g}hz-{material.name}-1layer'
            linear, hertz = _load(name), _load(name + CONTACT_CHECK_SUFFIX)
            if linear is None or hertz is None:
                continue
            layer, _ = _layer_and_bed(motions, frequency, coefficients)
            drop = _load(f'drop-{material.name}{CONTACT_CHECK_SUFFIX}')
            rows.append({'material': material.name, 'frequency_hz': frequency,
                         'linear_m_s': float(np.mean(linear['block_speeds_m_s'])),
                         'hertz_mindlin_m_s': float(np.mean(hertz['block_speeds_m_s'])),
                         'model_m_s': float(layer['upper'].speed[0]),
                         'linear_restitution': effective_restitution(material),
                         'hertz_mindlin_restitution':
                             drop.get('effective_restitution') if drop else None})
    return rows


def _markdown(conveying, screening, products, drops, capacities, reposes,
              contacts=(), blindings=()) -> list[str]:
    lines = ['Conveying (the model: a layer, or a bed blended with its bottom layer by depth; '
             "the DEM material's friction, rolling resistance and drop-test restitution; "
             "\"fit\" runs fitted the layer's rolling hindrance, \"held out\" runs never seen; "
             'within: 10 % or 2 mm/s):', '',
             '| split | material | rolling | f [Hz] | tray | layers | DEM speed [m/s] (halves) | '
             'settled | model [m/s] | model / DEM | within |', '|' + '---|' * 11]
    for row in conveying:
        ratio = row['model_speed_m_s'] / row['dem_speed_m_s'] \
            if abs(row['dem_speed_m_s']) > 1e-4 else math.nan
        lines.append(f'| {row["split"]} | {row["material"]} | {row["rolling"]} | '
                     f'{row["frequency_hz"]:g} | {row["tray"]} | {row["layers"]} | '
                     f'{row["dem_speed_m_s"]:.4f} ({row["dem_halves_m_s"][0]:.4f}, '
                     f'{row["dem_halves_m_s"][1]:.4f}) | {"yes" if row["settled"] else "no"} | '
                     f'{row["model_speed_m_s"]:.4f} | {ratio:.2f} | '
                     f'{"yes" if row["within_goal"] else "no"} |')
    for split in ('fit', 'held out'):
        for rolling in ('blocked', 'free'):
            chosen = [row for row in conveying if row['split'] == split
                      and (row['rolling'] == 'blocked') == (rolling == 'blocked')]
            if chosen:
                settled = [row for row in chosen if row['settled']]
                lines.append(f'\n{split}, rotation {rolling}: '
                             f'{sum(row["within_goal"] for row in chosen)} of {len(chosen)} '
                             'runs within 10 % or 2 mm/s; of the '
                             f'{len(settled)} whose DEM settled, '
                             f'{sum(row["within_goal"] for row in settled)}.')
    lines += ['', 'Screening (batches; per class: the fraction passed by 1 s and by 3 s '
              'on the deck, DEM / model):', '',
              '| split | deck | material | rolling | f [Hz] | DEM / model speed [m/s] | '
              'sizes [mm] | passed at 1 s, DEM / model | at 3 s, DEM / model | '
              'largest difference | d50 at 3 s, DEM / model [mm] |', '|' + '---|' * 11]
    for row in screening:
        sizes = ' '.join(f'{s * 1000:g}' for s in row['sizes_m'])
        one, three = (' '.join(f'{d:.2f}/{m:.2f}' for d, m in zip(
            row['dem_passed'][at], row['model_passed'][at])) for at in ('1', '3'))
        worst = float(np.max(np.abs(screening_miss(row))))
        lines.append(f'| {row["split"]} | {row["tray"]} ({row["screen"]["kind"]} '
                     f'{row["screen"]["aperture"] * 1000:g} mm) | {row["material"]} | '
                     f'{row["rolling"]} | {row["frequency_hz"]:g} | {row["dem_speed_m_s"]:.3f} / '
                     f'{row["model_speed_m_s"]:.3f} | {sizes} | {one} | {three} | '
                     f'{worst:.2f} | {_mm(row["dem_d50_m"])} / {_mm(row["model_d50_m"])} |')
    for split in ('fit', 'held out'):
        for rolling in ('blocked', 'free'):
            misses = [screening_miss(row).ravel() for row in screening if row['split'] == split
                      and (row['rolling'] == 'blocked') == (rolling == 'blocked')]
            if misses:
                every = np.concatenate(misses)
                rms = float(np.sqrt(np.mean(every ** 2)))
                cuts = [d50_ratio(row) for row in screening if row['split'] == split
                        and (row['rolling'] == 'blocked') == (rolling == 'blocked')]
                cuts = [ratio for ratio in cuts if ratio is not None]
                lines.append(f'\n{split}, rotation {rolling}: RMS miss of the passed share '
                             f'{rms:.3f}, largest {np.max(np.abs(every)):.2f}; within 0.08: '
                             f'{int(np.sum(np.abs(every) <= 0.08))} of {len(every)} '
                             f'class-times; d50 within 10 %: '
                             f'{sum(abs(ratio - 1.0) <= 0.10 for ratio in cuts)} of '
                             f'{len(cuts)} runs (model / DEM '
                             + ', '.join(f'{ratio:.2f}' for ratio in cuts) + ').')
    lines += ['', "Products of a rod deck over the hole deck, each deck's passage at 3 s (the "
              "hole deck's classes):", '',
              '| material | f [Hz] | product | DEM [g] | model [g] | model / DEM |',
              '|' + '---|' * 6]
    for row in products:
        for product in ('upper', 'intermediate', 'lower'):
            dem, model = row['dem'][product], row['model'][product]
            lines.append(f'| {row["material"]} | {row["frequency_hz"]:g} | {product} | '
                         f'{dem * 1000:.2f} | {model * 1000:.2f} | '
                         f'{model / dem if dem > 0 else math.nan:.2f} |')
    lines += ['', 'Capacity at 10 Hz, the feed to the deck [kg/s] (model: recovery down by 5 %; '
              "VSMA: 95 % efficiency, over its shape factor's range):", '',
              '| set-up | screening kinetics | deck | screen | model | VSMA | model / VSMA |',
              '|' + '---|' * 7]
    for row in capacities:
        lines.append(f'| {row["set_up"]} | {row["kinetics"]} | {row["tray"]} | {row["screen"]} | '
                     f'{row["model_kg_s"]:.3f} | {row["vsma_low_kg_s"]:.3f}-'
                     f'{row["vsma_high_kg_s"]:.3f} | {row["ratio_low"]:.2f}-'
                     f'{row["ratio_high"]:.2f} |')
    if blindings:
        lines += ['', 'Blinding (held out: no fit sees it; stone, rotation blocked; the rod '
                  "deck, slot 6.5 mm, under each tray's motion; 80 fines each of 3 and 5 mm "
                  'under a layer of one oversize class, or none; the fines passed, DEM / model, '
                  'and at 3 s as a share of the fines alone):', '',
                  '| f [Hz] | tray | oversize [mm] (x gap) | layers | DEM bed [mm] | '
                  'passed at 1 s, 3 / 5 mm | at 3 s, 3 / 5 mm | at 3 s over the fines alone, '
                  '3 / 5 mm | largest difference |', '|' + '---|' * 9]
        for row in blindings:
            one, three = (' '.join(f'{d:.2f}/{m:.2f}' for d, m in zip(
                row['dem_passed'][at], row['model_passed'][at])) for at in ('1', '3'))
            share = '-'
            if row['oversize_m'] is not None and 'reference' in row:
                share = ' '.join(
                    f'{d / max(rd, 1e-9):.2f}/{m / max(rm, 1e-9):.2f}' for d, m, rd, rm in zip(
                        row['dem_passed']['3'], row['model_passed']['3'],
                        row['reference']['dem_passed']['3'],
                        row['reference']['model_passed']['3']))
            oversize = 'none' if row['oversize_m'] is None else \
                f'{row["oversize_m"] * 1000:g} ({row["oversize_to_gap"]:.2f})'
            lines.append(f'| {row["frequency_hz"]:g} | {row["tray"]} | '
                         f'{oversize} | {row["layers"]} | '
                         f'{row["dem_bed_depth_m"] * 1000:.1f} | {one} | {three} | {share} | '
                         f'{float(np.max(np.abs(screening_miss(row)))):.2f} |')
        every = np.concatenate([screening_miss(row).ravel() for row in blindings])
        oversize = np.concatenate([screening_miss(row).ravel() for row in blindings
                                   if row['oversize_m'] is not None])
        lines.append(f"\nheld out, blinding: RMS miss of the fines' passed share "
                     f'{float(np.sqrt(np.mean(every ** 2))):.3f}, largest '
                     f'{float(np.max(np.abs(every))):.2f}; within 0.08: '
                     f'{int(np.sum(np.abs(every) <= 0.08))} of {len(every)} class-times '
                     f'({int(np.sum(np.abs(oversize) <= 0.08))} of {len(oversize)} under '
                     'oversize).')
    lines += ['', 'Effective restitution (drop test, sphere on the deck): ' + ', '.join(
        f'{name} {drop["effective_restitution"]:.2f} (set {drop["set_restitution"]:g})'
        for name, drop in drops.items())]
    if contacts:
        lines += ['', 'The contact law, a thrown layer (rotation blocked, one layer, upper tray; '
                  'the same friction, restitution, size and density):', '',
                  '| material | f [Hz] | DEM linear [m/s] | DEM Hertz-Mindlin [m/s] | '
                  'Hertz-Mindlin / linear | model [m/s] | drop-test restitution, linear / '
                  'Hertz-Mindlin |', '|' + '---|' * 7]
        for row in contacts:
            drop = row['hertz_mindlin_restitution']
            lines.append(f'| {row["material"]} | {row["frequency_hz"]:g} | '
                         f'{row["linear_m_s"]:.4f} | {row["hertz_mindlin_m_s"]:.4f} | '
                         f'{row["hertz_mindlin_m_s"] / row["linear_m_s"]:.2f} | '
                         f'{row["model_m_s"]:.4f} | {row["linear_restitution"]:.2f} / '
                         + ('-' if drop is None else f'{drop:.2f}') + ' |')
    if reposes:
        lines += ['', 'Angle of repose (a heap poured on a rough plate): ' + ', '.join(
            f'{name} {repose["angle_of_repose_deg"]:.1f} deg ('
            + ('rotation blocked' if repose['blocked_rotation'] else
               f'rolling resistance {repose["rolling_friction"]:g}') + ')'
            for name, repose in reposes.items())]
    return lines


def _plots(folder: Path, conveying, screening) -> None:
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    folder.mkdir(parents=True, exist_ok=True)
    figure, axis = pyplot.subplots(figsize=(7, 6))
    for layers, marker in ((1, 'o'), (4, 's')):
        for rolling, colour in (('blocked', 'tab:grey'), ('free', 'tab:blue')):
            for split in ('fit', 'held out'):
                rows = [row for row in conveying if row['layers'] == layers
                        and (row['rolling'] == 'blocked') == (rolling == 'blocked')
                        and row['split'] == split]
                if not rows:
                    continue
                axis.scatter([row['dem_speed_m_s'] for row in rows],
                             [row['model_speed_m_s'] for row in rows], marker=marker,
                             facecolors=colour if split == 'fit' else 'none',
                             edgecolors=colour,
                             label=f'{layers} layer{"s" if layers > 1 else ""}, rotation '
                             f'{rolling}, {split}')
    top = max([row['dem_speed_m_s'] for row in conveying] + [0.3])
    line = np.geomspace(1e-3, top, 50)
    axis.plot(line, line, color='grey')
    tolerance = np.maximum(0.1 * line, 0.002)
    axis.fill_between(line, np.maximum(line - tolerance, 1e-4), line + tolerance,
                      color='grey', alpha=0.2, label='±10 % or 2 mm/s')
    axis.set_xscale('log')
    axis.set_yscale('log')
    axis.set_xlabel('DEM bed speed [m/s]')
    axis.set_ylabel('model speed [m/s]')
    axis.set_title('conveying: model against DEM (hollow: held out)')
    axis.legend(fontsize='x-small')
    axis.grid(True, alpha=0.3)
    figure.tight_layout()
    figure.savefig(folder / 'dem_conveying.png', dpi=110)
    pyplot.close(figure)
    columns = min(6, max(1, len(screening)))
    grid_rows = max(1, math.ceil(len(screening) / columns))
    figure, axes = pyplot.subplots(grid_rows, columns, figsize=(3.2 * columns, 3.0 * grid_rows),
                                   squeeze=False)
    for axis in axes.ravel()[len(screening):]:
        axis.set_visible(False)
    for axis, row in zip(axes.ravel(), screening):
        sizes = np.asarray(row['sizes_m']) * 1000
        for seconds, colour in zip(('1', '3'), ('tab:blue', 'tab:red')):
            axis.plot(sizes, row['dem_passed'][seconds], 'o-', color=colour,
                      label=f'DEM {seconds} s')
            axis.plot(sizes, row['model_passed'][seconds], '--', color=colour,
                      label=f'model {seconds} s')
        axis.set_title(f'{row["tray"]} {row["material"]} {row["frequency_hz"]:g} Hz'
                       f' ({row["split"]})', fontsize='small')
        axis.set_ylim(-0.02, 1.02)
        axis.set_xlabel('size [mm]')
        axis.grid(True, alpha=0.3)
    axes[0][0].set_ylabel('fraction passed')
    axes[0][0].legend(fontsize='x-small')
    figure.tight_layout()
    figure.savefig(folder / 'dem_screening.png', dpi=100)
    pyplot.close(figure)


def main(argv=None) -> int:
    """Print the comparison; optionally the fits, its plots, its numbers and the docs block."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--plots', type=Path, help='write the comparison plots here')
    parser.add_argument('--json', type=Path, help='write every number here')
    parser.add_argument('--fit', action='store_true',
                        help="print the layer's rolling hindrance and the screening kinetics "
                        'that fit the training runs (the package holds them)')
    parser.add_argument('--update', type=Path, metavar='FILE.md',
                        help='write the tables between the dem:start and dem:end markers')
    options = parser.parse_args(argv)
    motions = tray_motions(Linkage(Geometry.paper()), {})
    if options.fit:
        layer = fit_layer_hindrance(motions)
        blinding, percolation, stratification = fit_kinetics(motions)
        print(f'fit on the training runs: LAYER_ROLLING_HINDRANCE {layer:g}; '
              f'material.blinding {blinding:g}, '
              f'material.percolation_time {percolation:g} s, '
              f'material.stratification {stratification:g}')
    conveying = conveying_rows(motions)
    screening = screening_rows(motions)
    products = product_rows(screening)
    drops = {material.name: _load(f'drop-{material.name}')
             for material in (*MATERIALS, *ROLLING_MATERIALS)}
    drops = {name: drop for name, drop in drops.items() if drop}
    reposes = {material.name: _load(f'repose-{material.name}')
               for material in (*MATERIALS, *ROLLING_MATERIALS)}
    reposes = {name: repose for name, repose in reposes.items() if repose}
    capacities = capacity_rows()
    contacts = contact_rows(motions)
    blindings = blinding_rows(motions)
    lines = _markdown(conveying, screening, products, drops, capacities, reposes, contacts,
                      blindings)
    for line in lines:
        print(line)
    if options.update:
        text = options.update.read_text(encoding='utf-8')
        start, end = '<!-- dem:start -->', '<!-- dem:end -->'
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        images = ('\n\n![conveying: model against DEM](images/dem_conveying.png)\n\n'
                  '![screening: passage per class, DEM and model](images/dem_screening.png)\n')
        options.update.write_text(head + start + '\n' + '\n'.join(lines) + images + end + tail,
                                  encoding='utf-8')
    if options.plots:
        _plots(options.plots, conveying, screening)
    if options.json:
        options.json.write_text(json.dumps({'conveying': conveying, 'screening': screening,
                                            'products': products, 'drops': drops,
                                            'reposes': reposes, 'capacities': capacities,
                                            'contacts': contacts, 'blindings': blindings,
                                            'conveying_size_m': CONVEYING_SIZE}, indent=1),
                                encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
