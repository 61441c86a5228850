# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The DEM cases: each tray's computed motion, the two materials and the decks of the check.

Every case is a JSON file that ``yade_deck.py`` runs in Yade. The deck velocity comes from the
twin's linkage (the paper's geometry) at constant crank speed, sampled over one turn: the
deck is driven by the machine's real motion, not a sinusoid of the same amplitude.
"""

from dataclasses import dataclass
import math

import numpy as np

from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage

#: Samples of the deck velocity per crank turn (Yade interpolates between them).
VELOCITY_SAMPLES = 720


@dataclass(frozen=True)
class DemMaterial:
    """A DEM material: the spheres' density, friction (sphere-sphere and sphere-deck), restitution.

    ``restitution`` is the contact law's parameter; the effective one, measured by a drop test,
    is reported beside every comparison (a normal force that may not pull makes it larger).
    ``rolling_friction`` None: rotation blocked, Yade's ViscElMat contact (the first check);
    a number: rotation free, the Hertz-Mindlin contact with that elastic-plastic rolling
    resistance (0: free spheres).
    """

    name: str
    density: float
    friction: float
    restitution: float
    young: float = 2.0e6
    rolling_friction: float | None = None

    def as_dict(self) -> dict:
        """Return the material as the case file holds it."""
        material = {'density': self.density, 'friction': self.friction,
                    'restitution': self.restitution, 'young': self.young}
        if self.rolling_friction is not None:
            material['rolling_friction'] = self.rolling_friction
        return material

    @property
    def contact(self) -> dict:
        """Return the case keys that choose the contact law (yade_deck.py)."""
        if self.rolling_friction is None:
            return {}
        return {'contact': 'mindlin', 'blocked_rotation': False}


#: The two materials of the check: a crushed stone (quartz-like, rough) and a smoother,
#: lighter granulate.
MATERIALS = (
    DemMaterial('stone', density=2650.0, friction=0.5, restitution=0.25),
    DemMaterial('granulate', density=1200.0, friction=0.35, restitution=0.4),
)
#: The materials of the rolling check (rotation free, as a DEM user sets spheres up): round,
#: free-rolling beads; a granulate of rounded pellets with a little rolling resistance; an
#: angular, stone-like gravel that hardly rolls (its rolling resistance stands for the shape).
ROLLING_MATERIALS = (
    DemMaterial('beads', density=2500.0, friction=0.3, restitution=0.5, rolling_friction=0.0),
    DemMaterial('pellets', density=1200.0, friction=0.35, restitution=0.4,
                rolling_friction=0.05),
    DemMaterial('gravel', density=2650.0, friction=0.5, restitution=0.25, rolling_friction=0.25),
)
#: The DEM's sphere sizes: the conveying runs' one size, and the screening runs' classes.
CONVEYING_SIZE = 0.004
SCREENING_SIZES = {'slot': (0.003, 0.004, 0.005, 0.006, 0.0075),
                   'round': (0.002, 0.0028, 0.0036, 0.0044, 0.0055)}
#: The DEM's screens: the upper tray's rod (slot) deck and the intermediate tray's hole deck.
SCREENS = {'upper': {'kind': 'slot', 'aperture': 0.0065, 'open_area': 0.5},
           'intermediate': {'kind': 'round', 'aperture': 0.0045, 'open_area': 0.4}}


def deck_velocity(tray: str, frequency_hz: float, deck_angle: float = 0.0,
                  geometry: Geometry | None = None) -> np.ndarray:
    """Return the tray's velocity over one turn in the deck's frame [m/s], (samples, 2)."""
    linkage = Linkage(geometry or Geometry.paper())
    omega = 2.0 * math.pi * frequency_hz
    phase = np.linspace(0.0, 2.0 * math.pi, VELOCITY_SAMPLES, endpoint=False)
    velocity = linkage.solve(phase, omega, 0.0).tray(tray).velocity
    cos, sin = math.cos(deck_angle), math.sin(deck_angle)
    return np.column_stack([velocity[:, 0] * cos + velocity[:, 1] * sin,
                            -velocity[:, 0] * sin + velocity[:, 1] * cos])


#: The contact-law check: the rotation-blocked materials' one layer on the upper tray (thrown
#: from 10 Hz) again with Hertz-Mindlin, the contact of the rotation-free runs (and most DEM
#: users' default), their friction, restitution, size and density unchanged.
CONTACT_CHECK_SUFFIX = '-hertz-mindlin'
HERTZ_MINDLIN_BLOCKED = {'contact': 'mindlin', 'blocked_rotation': True}


def contact_check_cases(frequencies=(8.0, 10.0, 12.0)) -> list[dict]:
    """Return the contact-law check's cases: each a layer case, and a drop test, renamed."""
    cases = []
    for material in MATERIALS:
        cases.append({'name': f'drop-{material.name}{CONTACT_CHECK_SUFFIX}',
                      'script': 'yade_drop.py', 'material': material.as_dict(),
                      **HERTZ_MINDLIN_BLOCKED})
        for frequency in frequencies:
            case = conveying_case('upper', frequency, material, 1)
            case.update(HERTZ_MINDLIN_BLOCKED, name=case['name'] + CONTACT_CHECK_SUFFIX)
            cases.append(case)
    return cases


def conveying_case(tray: str, frequency_hz: float, material: DemMaterial, layers: int,
                   seed: int = 1) -> dict:
    """Return a conveying case: one sphere size, ``layers`` deep, on a plain deck."""
    length, width = 0.08, 0.04 if layers == 1 else 0.024
    # spheres for the layers at a random packing's solid fraction (0.6 in the bed; a layer
    # covers about 0.8 of a hexagonal one's area)
    if layers == 1:
        count = int(0.8 * length * width / (CONVEYING_SIZE ** 2 * math.sqrt(3) / 2))
    else:
        count = int(0.6 * length * width * layers * CONVEYING_SIZE
                    / (math.pi / 6 * CONVEYING_SIZE ** 3))
    return {
        'name': f'conveying-{tray}-{frequency_hz:g}hz-{material.name}-{layers}layer',
        'seed': seed, 'frequency_hz': frequency_hz,
        'deck_velocity': deck_velocity(tray, frequency_hz).tolist(),
        'deck': {'kind': 'none', 'cell_length': length, 'cell_width': width},
        'material': material.as_dict(), **material.contact,
        'particles': {'sizes': [CONVEYING_SIZE], 'counts': [count]},
        'settle_cycles': 20, 'measure_cycles': 20, 'blocks': 4,
    }


def screening_case(tray: str, frequency_hz: float, material: DemMaterial, per_class: int,
                   cycles: int, seed: int = 1) -> dict:
    """Return a batch screening case on ``tray``'s screen: ``per_class`` spheres of each class."""
    screen = SCREENS[tray]
    deck = {'kind': screen['kind'], 'aperture': screen['aperture'], 'thickness': 0.002}
    if screen['kind'] == 'slot':
        pitch = screen['aperture'] / screen['open_area']
        deck.update(periods=4, cell_width=4 * pitch, cell_length=0.08)
    else:
        pitch = screen['aperture'] * math.sqrt(math.pi / (4.0 * screen['open_area']))
        deck.update(pitch=pitch, cell_length=12 * pitch, cell_width=5 * pitch)
    return {
        'name': f'screening-{tray}-{frequency_hz:g}hz-{material.name}',
        'seed': seed, 'frequency_hz': frequency_hz,
        'deck_velocity': deck_velocity(tray, frequency_hz).tolist(),
        'deck': deck, 'material': material.as_dict(), **material.contact,
        'particles': {'sizes': list(SCREENING_SIZES[screen['kind']]),
                      'counts': [per_class] * len(SCREENING_SIZES[screen['kind']])},
        'gate_cycles': 3, 'settle_cycles': 0, 'measure_cycles': cycles, 'blocks': 4,
    }


#: The blinding series: the rod deck (``SCREENS['upper']``) under each tray's motion,
#: fines that pass it easily (3 and 5 mm, :data:`BLINDING_FINES` each) under one oversize
#: class a little to much larger than the gap (1.15, 1.46 and 1.85 of it), a layer of it, or
#: none: how much the oversize at the screen slows the fines is the blinding alone, at sizes
#: the screening batches (whose largest class is 1.15 of the gap) never had.
BLINDING_FINES_SIZES = (0.003, 0.005)
BLINDING_FINES = 80
BLINDING_OVERSIZE = (0.0075, 0.0095, 0.012)
BLINDING_TRAYS = ('upper', 'intermediate')
BLINDING_FREQUENCIES = (8.0, 10.0, 12.0)


def blinding_case_name(tray: str, frequency_hz: float, material: str,
                       oversize: float | None, layers: float) -> str:
    """Return a blinding case's name (its result's file name, without ``.json``)."""
    label = 'none' if oversize is None or layers <= 0 else \
        f'{oversize * 1000:g}mm-{layers:g}layer'
    return f'blinding-{tray}-{frequency_hz:g}hz-{material}-{label}'


def blinding_case(tray: str, frequency_hz: float, material: DemMaterial,
                  oversize: float | None, layers: float, cycles: int) -> dict:
    """Return a blinding case: the rod deck under ``tray``'s motion, fines under oversize.

    ``oversize`` None (or ``layers`` 0): the fines alone, the series' reference. Otherwise
    ``layers`` of that size, each covering 0.8 of the cell's area with hexagonally packed
    spheres, as a conveying layer does.
    """
    case = screening_case('upper', frequency_hz, material, BLINDING_FINES, cycles)
    deck = case['deck']
    sizes, counts = list(BLINDING_FINES_SIZES), [BLINDING_FINES] * len(BLINDING_FINES_SIZES)
    if oversize is not None and layers > 0:
        area = deck['cell_length'] * deck['cell_width']
        sizes.append(oversize)
        counts.append(int(round(layers * 0.8 * area / (oversize ** 2 * math.sqrt(3) / 2))))
    case.update(name=blinding_case_name(tray, frequency_hz, material.name, oversize, layers),
                deck_velocity=deck_velocity(tray, frequency_hz).tolist(),
                particles={'sizes': sizes, 'counts': counts}, motion_tray=tray)
    return case


#: Each tray's runs of the series: (oversize, layers); None is the fines alone.
BLINDING_RUNS = ((None, 0), *((size, 1) for size in BLINDING_OVERSIZE),
                 (BLINDING_OVERSIZE[0], 2))


def blinding_cases(seconds: float, materials=None) -> list[dict]:
    """Return the blinding series (:data:`BLINDING_RUNS`), ``seconds`` long, stone by default."""
    return [blinding_case(tray, frequency, material, oversize, layers,
                          int(round(seconds * frequency)))
            for material in materials or MATERIALS[:1]
            for frequency in BLINDING_FREQUENCIES
            for tray in BLINDING_TRAYS
            for oversize, layers in BLINDING_RUNS]
