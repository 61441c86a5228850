# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Passage through a screen: the probability of one trial, and the partition curve's figures.

One trial is a particle at the screen surface meeting the deck once: a landing after a hop,
or sliding over one opening. It passes when its centre falls where the opening leaves room
for it (Gaudin's geometric probability, for a sphere of diameter d landing at random):

- round holes of diameter a, or square holes of side a: ``open_area * (1 - d/a)**2``;
- slots of gap a (between rods): ``open_area * (1 - d/a)``;
- never for d >= a, and never through a plain deck.

A particle that rolls is guided into an opening it fits: over the edge of it, it rolls in
where a particle that slides would stay. It meets the opening as a particle smaller by a share
m of its size would, ``d -> (1 - m) d`` in both laws (and still never for d >= a), with
``m = 1 - mu_r,eff / mu`` from the rolling resistance it meets in a layer
(:func:`self_centring`; half of it over a slot, :data:`SLOT_GUIDANCE`): 0 for a particle that
never rolls, Gaudin's law exactly.

After n trials a particle has passed with probability ``1 - (1 - p)**n``; a rate of trials
r [1/s] gives the passage rate ``r * -ln(1 - p)`` [1/s], which reproduces that law exactly for
one particle (the single-layer limit).

That is a landing's law. A particle sliding over a plate with holes is not placed at random:
it drops into every hole whose centre passes within ``(a - d) / 2`` of its own path, so per
metre slid it meets ``(a - d) / pitch**2`` holes it fits (the band it sweeps, times the holes
per square metre): linear in ``a - d``, where a landing's chance is quadratic
(:func:`sliding_capture`; docs/material.md compares both with DEM). Along the slots of a rod
deck a sliding particle crosses no opening; there each pitch slid counts as one trial.

Blinding: a particle a little larger than the openings lodges in them and takes their area
from every other (:func:`lodged_area`): a rod deck centres a sphere of size a to 2a in its slot
(it covers d along the slot, d*a of open area), a hole seats one of a to 1.5a (it covers the
hole; a smaller one passes: DEM's near-size spheres of 0.98a pass a hole deck in seconds).
What share of the open area the lodged particles take is
:meth:`~shaker_twin.model.material.flow.MaterialFlow.passing_share`'s, with the material's
``material.blinding``. DEM's blinding series contradicts the slot's part: there a layer of
oversize rides over a rod deck's slots and knocks the fines onto the gaps, and fines alone
stall on the bars (docs/material.md, "Blinding on a rod deck"); the law stays until one that
follows both is built.
"""

import math

import numpy as np

from shaker_twin.model.material.conveying import effective_rolling_friction
from shaker_twin.model.material.properties import Screen


#: How much of a rolling particle's guidance into an opening a slot gives, against a hole: a
#: hole guides a particle rolling over its edge from every direction, a slot only across its
#: gap, while the particles roll mostly along the deck, that is along the slots: half. From
#: that geometry, not fitted; but chosen after the DEM runs, fitted and held out, were seen
#: (docs/material.md says so).
SLOT_GUIDANCE = 0.5


def _room(screen: Screen, sizes: np.ndarray, self_centring: float) -> np.ndarray:
    # the share of the opening's width that leaves room for a particle's centre; one that rolls
    # is guided into an opening it fits, as a particle smaller by that share would be
    if screen.kind == 'slot':
        self_centring *= SLOT_GUIDANCE
    fits = sizes < screen.aperture
    room = np.clip(1.0 - (1.0 - self_centring) * sizes / screen.aperture, 0.0, 1.0)
    return np.where(fits, room, 0.0)


def passage_probability(screen: Screen, sizes, self_centring: float = 0.0) -> np.ndarray:
    """Return the probability that a particle of each size passes in one trial.

    ``self_centring`` (0..1, :func:`self_centring`): how far a particle that rolls is guided
    into an opening it fits; 0 keeps Gaudin's law.
    """
    sizes = np.asarray(sizes, dtype=np.float64)
    if screen.is_plain:
        return np.zeros_like(sizes)
    power = 1.0 if screen.kind == 'slot' else 2.0
    return screen.open_area * _room(screen, sizes, self_centring) ** power


def passage_rate_per_trial(screen: Screen, sizes, self_centring: float = 0.0) -> np.ndarray:
    """Return ``-ln(1 - p)``: the passage rate per unit trial rate of each size (module doc)."""
    return -np.log1p(-passage_probability(screen, sizes, self_centring))


def sliding_capture(screen: Screen, sizes, self_centring: float = 0.0) -> np.ndarray:
    """Return each size's passage rate per metre slid over the deck [1/m] (module doc)."""
    sizes = np.asarray(sizes, dtype=np.float64)
    if screen.is_plain:
        return np.zeros_like(sizes)
    if screen.kind == 'slot':
        return passage_rate_per_trial(screen, sizes, self_centring) / screen.pitch
    return screen.aperture * _room(screen, sizes, self_centring) / screen.pitch ** 2


def self_centring(friction: float, rolling_friction: float, hindrance: float) -> float:
    """Return how far a particle that rolls is guided into an opening it fits (0..1).

    A sphere over the edge of an opening it fits rolls in where its rolling resistance lets
    it: ``1 - mu_r,eff / mu``, with the resistance it meets in a layer
    (:func:`~shaker_twin.model.material.conveying.effective_rolling_friction`). 0 for a
    particle that never rolls (``mu_r >= mu``): Gaudin's law.
    """
    if friction <= 0.0:
        return 0.0
    effective = float(effective_rolling_friction(friction, rolling_friction, hindrance))
    return max(0.0, 1.0 - effective / float(friction))


#: The sizes that lodge in an opening, as shares of the aperture: (from, to), per kind.
LODGING_SIZES = {'slot': (1.0, 2.0), 'round': (1.0, 1.5), 'square': (1.0, 1.5)}


def lodged_area(screen: Screen, sizes) -> np.ndarray:
    """Return the open area [m^2] one lodged particle of each size takes (0: it does not lodge).

    A slot's lodged sphere covers its own size along the slot (d * a); a hole's covers the
    hole. Nothing lodges in a plain deck.
    """
    sizes = np.asarray(sizes, dtype=np.float64)
    if screen.is_plain:
        return np.zeros_like(sizes)
    low, high = LODGING_SIZES[screen.kind]
    lodges = (sizes >= low * screen.aperture) & (sizes < high * screen.aperture)
    if screen.kind == 'slot':
        area = sizes * screen.aperture
    elif screen.kind == 'round':
        area = np.full_like(sizes, math.pi / 4.0 * screen.aperture ** 2)
    else:
        area = np.full_like(sizes, screen.aperture ** 2)
    return np.where(lodges, area, 0.0)


def size_at(partition, sizes, level: float) -> float | None:
    """Return the size at which the partition curve falls to ``level`` (log-interpolated).

    The curve ``partition`` (fraction passing per class) falls with size. None when it does
    not cross ``level`` within the classes.
    """
    partition = np.asarray(partition, dtype=np.float64)
    sizes = np.asarray(sizes, dtype=np.float64)
    above = partition >= level
    if not above.any() or above.all():
        return None
    # the last class at or above the level, and the first below it after that
    last = int(np.max(np.nonzero(above)[0]))
    if last + 1 >= len(sizes):
        return None
    high, low = partition[last], partition[last + 1]
    weight = (high - level) / (high - low) if high > low else 0.0
    return float(math.exp(math.log(sizes[last])
                          + weight * (math.log(sizes[last + 1]) - math.log(sizes[last]))))


def cut_figures(partition, sizes) -> dict:
    """Return a partition curve's cut size and sharpness.

    ``d50_m``: the size that passes with probability 0.5; ``sharpness``: d75 / d25, the size
    passing with probability 0.75 over the one passing with 0.25 (1 is a perfect cut, smaller
    is blunter). None where the curve does not reach the level within the classes.
    """
    d50, d75, d25 = (size_at(partition, sizes, level) for level in (0.5, 0.75, 0.25))
    return {'d50_m': d50,
            'sharpness': None if d75 is None or d25 is None else d75 / d25}
