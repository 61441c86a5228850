# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The material fed to the machine and the three decks it meets: parameters and their checks.

The paper gives no deck or screen dimensions and no material. The defaults are a documented,
plausible LABORATORY set-up, chosen so that at the paper's 10 Hz every tray conveys and the
two screens cut where a staged screening would (the upper, rod deck's gap larger than the
intermediate, hole deck's opening; the lower deck plain):

- decks 0.6 m long and 0.2 m wide, horizontal (the kinematics' ``trays.<tray>.deck_angle``);
- upper: a rod screen (``slot``), 6 mm gaps between rods as wide (open area 0.5);
- intermediate: a rod screen with 3 mm gaps (open area 0.4). The paper's machine has a hole
  screen there, but its intermediate tray does not throw at 10 Hz (throw number 0.38): on a
  punched plate near-size particles seat in the holes and lock the bed (DEM,
  docs/material.md), and the twin warns of it (``screen.kind: round`` shows it); along the
  slots of a rod deck they slide on;
- lower: plain;
- a crushed quartz-like material, 0.5 to 10 mm in 12 classes (particle density 2650 kg/m^3,
  loose bulk density 1500 kg/m^3, friction 0.5 on steel), fed at 0.02 kg/s (72 kg/h).

Replace them with your machine's and your material's: every value is a parameter.
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping

import numpy as np

from shaker_twin.model.errors import ModelError
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.schema import ParameterSpec, values_from

#: Screen kinds: no openings, round holes, square holes, slots (the gap between rods).
SCREEN_KINDS = ('none', 'round', 'square', 'slot')
#: How far the fractions may sum from 1 (they are written with a few digits).
FRACTION_SUM_TOLERANCE = 1e-6

_DEFAULT_SIZES = (0.0005, 0.0008, 0.0012, 0.0016, 0.002, 0.0025, 0.0032, 0.004, 0.005, 0.0063,
                  0.008, 0.01)
_DEFAULT_FRACTIONS = (0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10, 0.11, 0.11, 0.10, 0.10, 0.09)
_DEFAULT_SCREENS = {'upper': ('slot', 0.006, 0.5), 'intermediate': ('slot', 0.003, 0.4),
                    'lower': ('none', 0.0, 0.0)}

#: The material and its feed (node ``material``; the same names in a file for ``screening``).
MATERIAL_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('feed.rate', 0.02, 'kg/s', "mass flow fed onto the upper tray's feed end",
                  minimum=0.0, maximum=1000.0, read_only=False),
    ParameterSpec('material.sizes', _DEFAULT_SIZES, 'm',
                  'size classes: representative particle diameters, ascending',
                  minimum=1e-6, maximum=1.0),
    ParameterSpec('material.mass_fractions', _DEFAULT_FRACTIONS, '',
                  "the feed's mass share of each size class; sums to 1", minimum=0.0,
                  maximum=1.0),
    ParameterSpec('material.particle_density', 2650.0, 'kg/m^3',
                  'solid density of the particles', minimum=10.0, maximum=25000.0),
    ParameterSpec('material.bulk_density', 1500.0, 'kg/m^3', 'loose bulk density of the bed',
                  minimum=1.0, maximum=25000.0),
    ParameterSpec('material.friction', 0.5, '', 'particle-deck Coulomb friction coefficient '
                  '(static = kinetic) of the conveying model', minimum=0.0, maximum=100.0),
    # 1.0 and 0.0 keep the sliding point mass with a plastic landing, the model before these
    # two existed: a particle whose rolling resistance is at least its friction never rolls
    ParameterSpec('material.rolling_friction', 1.0, '',
                  'rolling resistance mu_r: a torque of at most mu_r r F_n at each contact '
                  "(EDEM's type A, Yade's etaRoll); 0 free spheres, >= material.friction "
                  'rotation blocked', minimum=0.0, maximum=1.0),
    ParameterSpec('material.restitution', 0.0, '',
                  'effective normal restitution of a particle landing on the deck, as a drop '
                  'test measures it (0: plastic landing)', minimum=0.0, maximum=1.0),
    # blinding and percolation: fitted to the DEM screening runs (python -m
    # benchmarks.dem.compare --fit; docs/material.md); 0 and 0 give the model before them
    ParameterSpec('material.blinding', 2.0, '',
                  'blinding: how much open area particles lodged in the openings take, as a '
                  'multiple of the area they cover (0: the openings stay free)', minimum=0.0,
                  maximum=20.0),
    ParameterSpec('material.percolation_time', 0.4, 's',
                  'stratification: the time a particle of the bed layer size takes to sift down '
                  'one layer to the screen (0: the bed is mixed down to the screen at once)',
                  minimum=0.0, maximum=100.0),
    ParameterSpec('material.stratification', 0.6, '',
                  'how sorted by size the bed is at the screen: 0 mixed (each class at the '
                  'screen in proportion), 1 sorted (the finest fill the layer at the screen '
                  'first, the coarse reach it as the fines pass)', minimum=0.0, maximum=1.0),
)

#: The material's friction on the decks: the point mass's mu (``sweep``, ``bringup``) too.
FRICTION = next(spec for spec in MATERIAL_PARAMETERS if spec.name == 'material.friction')
#: How it rolls and bounces: the point mass's too.
ROLLING_FRICTION = next(spec for spec in MATERIAL_PARAMETERS
                        if spec.name == 'material.rolling_friction')
RESTITUTION = next(spec for spec in MATERIAL_PARAMETERS if spec.name == 'material.restitution')

#: Per tray: the deck's size and its screen.
DECK_PARAMETERS: tuple[ParameterSpec, ...] = tuple(
    spec for tray in TRAYS for spec in (
        ParameterSpec(f'trays.{tray}.deck.length', 0.6, 'm',
                      f'length of the {tray} deck, feed end to discharge end', minimum=0.01,
                      maximum=100.0),
        ParameterSpec(f'trays.{tray}.deck.width', 0.2, 'm', f'width of the {tray} deck',
                      minimum=0.005, maximum=20.0),
        ParameterSpec(f'trays.{tray}.screen.kind', _DEFAULT_SCREENS[tray][0], '',
                      f"the {tray} deck's screen: none (plain), round or square holes, or slot "
                      '(the gap between rods)', choices=SCREEN_KINDS),
        ParameterSpec(f'trays.{tray}.screen.aperture', _DEFAULT_SCREENS[tray][1], 'm',
                      'hole diameter, square side or slot gap (0 for a plain deck)',
                      minimum=0.0, maximum=1.0),
        ParameterSpec(f'trays.{tray}.screen.open_area', _DEFAULT_SCREENS[tray][2], '',
                      'open fraction of the deck (0 for a plain deck)', minimum=0.0,
                      maximum=1.0),
    ))


class MaterialError(ModelError):
    """A material or deck that cannot be used; the message names the parameter.

    ``parameter`` is its name.
    """

    def __init__(self, message: str, parameter: str = ''):
        super().__init__(message)
        self.parameter = parameter


@dataclass(frozen=True)
class Material:
    """The fed material: size classes [m] with the feed's mass fractions, densities, friction.

    ``rolling_friction`` and ``restitution``: how the particles roll and bounce on the decks
    (the defaults: they never roll, and land plastically); ``blinding``: how much open area
    the particles lodged in a screen's openings take (0: none); ``percolation_time``: how
    long a particle takes to sift down a layer of bed to the screen (0: at once);
    ``stratification``: how sorted by size the bed is at the screen (0 mixed, 1 the finest
    at the bottom).
    """

    sizes: np.ndarray
    mass_fractions: np.ndarray
    particle_density: float
    bulk_density: float
    friction: float
    rolling_friction: float = 1.0
    restitution: float = 0.0
    blinding: float = 2.0
    percolation_time: float = 0.4
    stratification: float = 0.6


@dataclass(frozen=True)
class Screen:
    """A deck's openings: kind (:data:`SCREEN_KINDS`), aperture [m], open area fraction."""

    kind: str
    aperture: float
    open_area: float

    @property
    def is_plain(self) -> bool:
        """Return whether the deck has no openings."""
        return self.kind == 'none'

    @property
    def pitch(self) -> float:
        """Return the distance between neighbouring openings [m] (square pattern for holes).

        A particle sliding over the deck passes over one opening per pitch. Infinite for a
        plain deck.
        """
        if self.is_plain:
            return math.inf
        if self.kind == 'round':
            return self.aperture * math.sqrt(math.pi / (4.0 * self.open_area))
        if self.kind == 'square':
            return self.aperture / math.sqrt(self.open_area)
        return self.aperture / self.open_area


@dataclass(frozen=True)
class Deck:
    """A tray's deck: length and width [m] and its screen."""

    length: float
    width: float
    screen: Screen


def material_from_parameters(parameters: Mapping[str, Any]) -> Material:
    """Return the material of ``parameters`` (defaults for those absent), checked.

    Raises :class:`MaterialError` naming the parameter: a value out of range, sizes not
    strictly ascending, fractions of another length or not summing to 1.
    """
    values = _values(MATERIAL_PARAMETERS, parameters)
    sizes = np.asarray(values['material.sizes'], dtype=np.float64)
    fractions = np.asarray(values['material.mass_fractions'], dtype=np.float64)
    if np.any(np.diff(sizes) <= 0.0):
        where = int(np.argmax(np.diff(sizes) <= 0.0))
        raise MaterialError(f'material.sizes must be strictly ascending: {sizes[where]:g} m is '
                            f'followed by {sizes[where + 1]:g} m', 'material.sizes')
    if len(fractions) != len(sizes):
        raise MaterialError(f'material.mass_fractions has {len(fractions)} values for '
                            f'{len(sizes)} material.sizes', 'material.mass_fractions')
    total = float(np.sum(fractions))
    if abs(total - 1.0) > FRACTION_SUM_TOLERANCE:
        raise MaterialError(f'material.mass_fractions must sum to 1, they sum to {total:.6g}',
                            'material.mass_fractions')
    if values['material.bulk_density'] > values['material.particle_density']:
        raise MaterialError(
            f'material.bulk_density ({values["material.bulk_density"]:g} kg/m^3) is above '
            f'material.particle_density ({values["material.particle_density"]:g} kg/m^3)',
            'material.bulk_density')
    return Material(sizes, fractions / total, values['material.particle_density'],
                    values['material.bulk_density'], values['material.friction'],
                    values['material.rolling_friction'], values['material.restitution'],
                    values['material.blinding'], values['material.percolation_time'],
                    values['material.stratification'])


def decks_from_parameters(parameters: Mapping[str, Any]) -> dict[str, Deck]:
    """Return each tray's deck from ``parameters`` (defaults for those absent), checked.

    Raises :class:`MaterialError` naming the parameter: a value out of range, an aperture or
    an open area on a plain deck, a screen without either.
    """
    values = _values(DECK_PARAMETERS, parameters)
    decks = {}
    for tray in TRAYS:
        prefix = f'trays.{tray}.screen'
        kind = values[f'{prefix}.kind']
        aperture, open_area = values[f'{prefix}.aperture'], values[f'{prefix}.open_area']
        if kind == 'none':
            for name, value in (('aperture', aperture), ('open_area', open_area)):
                if value != 0.0:
                    raise MaterialError(f'{prefix}.{name} = {value:g} on a plain deck '
                                        f'({prefix}.kind none): set it to 0 or choose a screen',
                                        f'{prefix}.{name}')
        else:
            for name, value in (('aperture', aperture), ('open_area', open_area)):
                if value <= 0.0:
                    raise MaterialError(f'{prefix}.{name} must be above 0 for a {kind} screen',
                                        f'{prefix}.{name}')
        decks[tray] = Deck(values[f'trays.{tray}.deck.length'],
                           values[f'trays.{tray}.deck.width'], Screen(kind, aperture, open_area))
    return decks


def _values(specs, parameters) -> dict:
    try:
        return values_from(specs, parameters)
    except ValueError as error:
        name = str(error).split(' ', 1)[0].split('[', 1)[0]
        raise MaterialError(str(error), name) from None
