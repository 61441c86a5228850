# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The material's flow through the three trays: conveying, staged screening, products.

Each deck is a row of ``cells`` along its length. Material enters the upper deck's first cell
(the feed), moves along at the bed's conveying speed ``v`` and leaves over the discharge end,
or through the screen. What passes a deck at a distance x from its feed end lands at the same
x on the deck below (the trays lie one above the other, feed ends aligned; past the end of a
shorter deck, on its last cell). Three products leave: the upper and intermediate oversize and
what the lower deck carries.

In a cell, class i passes at the rate ``k_i * phi_i * M_i`` [kg/s], M_i the class's mass in
the cell:

- ``k_i = n * -ln(1 - p_i) + s * c_i``: n landings per second (one per hop) with Gaudin's
  probability p_i for each, and s metres slid per second with c_i the holes per metre slid
  that the particle fits (both n and s from the point mass on the deck's real motion:
  :func:`shaker_twin.model.material.conveying.simulate_particle`; p_i and c_i:
  :mod:`shaker_twin.model.material.screening`);
- ``phi_i``: only the particles at the screen take trials. While the bed is no deeper than one
  layer (H <= lambda, the mass-mean particle size in the cell) all are there: separated
  screening. In a deeper bed only a layer's worth is, and the passage is limited by the bed,
  not the openings: crowded screening. Which particles make that layer is the bed's
  stratification S (``material.stratification``): mixed, every class has ``lambda / H`` of
  its mass there; sorted, the finest fill it first and the coarse reach it only as the fines
  pass. ``phi_i`` weighs the two, ``(1 - S) lambda / H + S clip((lambda - D_i) / h_i, 0, 1)``,
  with h_i the depth class i makes and D_i the depth the finer classes make
  (docs/material.md compares with DEM).

The bed depth is ``H = sum(M) / (rho_bulk * W * dx)`` and the bed moves at the point mass's
speed: a sparse layer's figures and a bed's (:func:`deck_conveying`), blended by ``phi`` for a
material that rolls or bounces, whose bed rides on its bottom layer (docs/material.md). Mass
is conserved class by class exactly: what enters a cell leaves it over its end or through the
screen. The steady state (:meth:`MaterialFlow.steady`) is the time-stepped state's
(:class:`FlowState`) fixed point, so the live node settles to exactly what ``screening``
prints.
"""

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from shaker_twin.model.material.cascade import cell_rates, cell_shares, steady_deck
from shaker_twin.model.material.conveying import (bed_carried_share, DeckMotion,
                                                  effective_rolling_friction,
                                                  LAYER_ROLLING_HINDRANCE, simulate_particle)
from shaker_twin.model.material.properties import Deck, Material
from shaker_twin.model.material.screening import (lodged_area, passage_rate_per_trial,
                                                  self_centring, sliding_capture)
from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY
from shaker_twin.model.mechanism.geometry import TRAYS

#: Cells along each deck. The steady cascade is a loop over them; the partition moves by
#: less than 0.01 between 60 and 480 cells for the default set-up (test_material: 0.0066 from
#: 960 cells, halving as the cells double; the misses against DEM are ten times that).
CELLS = 60
#: Below this speed along the deck [m/s] a tray does not convey (100 m/h would be 28 mm/s:
#: this is 0.36 m/h, where the point mass's own settling tolerance lies).
MIN_CONVEYING_SPEED = 1e-4
#: Fixed-point rounds per cell of the steady cascade (the bed depth depends on what stays).
STEADY_ROUNDS = 4
#: The cascade's order: the feed meets the upper deck first.
CASCADE = ('upper', 'intermediate', 'lower')


@dataclass(frozen=True)
class DeckConveying:
    """What each tray's motion does to the material, per operating point (arrays, P).

    ``speed``: the bed's mean conveying speed along the deck [m/s], positive towards the
    discharge end; ``landings``: hops landed per second [1/s]; ``sliding``: the path slid over
    the deck per second [m/s]; ``peak_tangential_g``: the deck's peak acceleration along
    itself, in g (what a particle seated in a hole must climb out with).
    """

    speed: np.ndarray
    landings: np.ndarray
    sliding: np.ndarray
    peak_tangential_g: np.ndarray

    def take(self, points) -> 'DeckConveying':
        """Return these figures at ``points`` only (indices)."""
        return DeckConveying(*(np.asarray(getattr(self, name))[points] for name in
                               ('speed', 'landings', 'sliding', 'peak_tangential_g')))

    def blend(self, bed: 'DeckConveying', layer_share) -> 'DeckConveying':
        """Return these (a sparse layer's) figures blended with ``bed``'s.

        ``layer_share`` (per point, 0..1) is the share of the material a layer's worth
        of bed holds at the screen, ``min(1, lambda / H)``: 1 keeps these, 0 gives ``bed``'s.
        """
        share = np.asarray(layer_share, dtype=np.float64)
        return DeckConveying(share * self.speed + (1.0 - share) * bed.speed,
                             share * self.landings + (1.0 - share) * bed.landings,
                             share * self.sliding + (1.0 - share) * bed.sliding,
                             self.peak_tangential_g)

    def trial_rate(self, deck: Deck) -> np.ndarray:
        """Return the trials per second a particle at the screen gets (module doc)."""
        if deck.screen.is_plain:
            return np.zeros_like(self.speed)
        return self.landings + self.sliding / deck.screen.pitch


def layer_share(bed_depth, layer) -> np.ndarray:
    """Return the share of a bed a layer is, ``min(1, lambda / H)``: 1 while it is no deeper.

    What weighs a sparse layer's conveying against a bed's (:meth:`DeckConveying.blend`).
    """
    bed_depth, layer = np.asarray(bed_depth, dtype=np.float64), np.asarray(layer, np.float64)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(bed_depth > layer, layer / bed_depth, 1.0)


def deck_conveying(motions: dict[str, DeckMotion] | Sequence[dict[str, DeckMotion]],
                   frequencies, friction, scales=None, rolling_friction=1.0,
                   restitution=0.0, bed: bool = False,
                   hindrance: float | None = None) -> dict[str, DeckConveying]:
    """Return each tray's :class:`DeckConveying` at constant crank ``frequencies`` [Hz].

    ``motions`` are the trays' motions over one turn (unit crank speed): one dict for every
    point, or a sequence of dicts, one per point (machines of different geometry or deck
    angles, as ``design`` compares them); ``friction``, ``rolling_friction`` and
    ``restitution`` are one value or one per point; ``scales`` (optional, one per frequency)
    multiplies every acceleration, for a rig whose trays move more or less than the twin's.
    ``bed``: the figures of a bed several particles deep, above its bottom layer (which
    conveys as a sparse layer does: :meth:`DeckConveying.blend` weighs the two), else those of
    a sparse layer: a particle rolling and landing with the material's restitution, its
    rolling hindered by neighbours (:data:`~shaker_twin.model.material.conveying.
    LAYER_ROLLING_HINDRANCE`; ``hindrance`` replaces it, for its fit, ``benchmarks.dem.compare
    --fit``). A bed slides and lands plastically at the full friction; on a deck that does not
    throw it, a bed on particles that roll keeps :func:`~shaker_twin.model.material.
    conveying.bed_carried_share` of that speed. One point-mass run covers every tray and point.
    """
    frequencies = np.atleast_1d(np.asarray(frequencies, dtype=np.float64))
    count = len(frequencies)
    per_point = list(motions) if not isinstance(motions, dict) else [motions]
    if len(per_point) not in (1, count):
        raise ValueError(f'{len(per_point)} sets of motions for {count} points')
    scale = np.ones_like(frequencies) if scales is None else np.broadcast_to(
        np.asarray(scales, dtype=np.float64), frequencies.shape)
    factor = (2.0 * math.pi * frequencies) ** 2 * scale
    tangential, normal, angles = [], [], []
    for tray in TRAYS:
        deck_angle = np.array([point[tray].deck_angle for point in per_point])
        along = np.stack([np.cos(deck_angle), np.sin(deck_angle)], axis=1)
        across = np.stack([-np.sin(deck_angle), np.cos(deck_angle)], axis=1)
        unit = np.stack([point[tray].unit_acceleration for point in per_point])
        tangential.append(factor[:, None] * np.einsum('pmk,pk->pm', unit, along))
        normal.append(factor[:, None] * np.einsum('pmk,pk->pm', unit, across))
        angles.append(np.broadcast_to(deck_angle, frequencies.shape))
    friction = np.broadcast_to(np.asarray(friction, dtype=np.float64), frequencies.shape)
    rolling_friction = np.broadcast_to(np.asarray(rolling_friction, dtype=np.float64),
                                       frequencies.shape)
    if bed:
        # never rolls (a rolling resistance at the friction), lands plastically
        rolling, bounce = friction, np.zeros(frequencies.shape)
    else:
        rolling = effective_rolling_friction(
            friction, rolling_friction,
            LAYER_ROLLING_HINDRANCE if hindrance is None else hindrance)
        bounce = np.broadcast_to(np.asarray(restitution, dtype=np.float64), frequencies.shape)
    run = simulate_particle(
        np.concatenate(tangential), np.concatenate(normal), np.tile(frequencies, len(TRAYS)),
        np.concatenate(angles), np.tile(friction, len(TRAYS)), np.tile(rolling, len(TRAYS)),
        np.tile(bounce, len(TRAYS)))
    speed = run.speed
    if bed:
        # lift-off: the deck's downward normal acceleration beats gravity's normal part
        gravity_normal = STANDARD_GRAVITY * np.cos(np.concatenate(angles))
        thrown = np.min(np.concatenate(normal), axis=1) + gravity_normal < 0.0
        carried = np.tile(bed_carried_share(friction, rolling_friction), len(TRAYS))
        speed = np.where(thrown, speed, carried * speed)
    result = {}
    for index, tray in enumerate(TRAYS):
        part = slice(index * count, (index + 1) * count)
        peak = np.max(np.abs(tangential[index]), axis=1) / STANDARD_GRAVITY
        result[tray] = DeckConveying(speed[part], run.landings[part], run.sliding[part],
                                     peak)
    return result


@dataclass
class TrayFlow:
    """One tray's flows per operating point: arrays (P,) or (P, classes) [kg/s, m, s].

    ``rate_in``, ``rate_through`` and ``rate_over_end`` are per class; ``bed_depth`` the mean
    over the deck, ``peak_bed_depth`` the deepest cell's, ``layer`` the mass-mean particle size
    where the bed is deepest (crowded screening beyond it); ``conveyed`` False where the tray
    does not carry the material to its end (its flows are then zero: no steady state exists).
    """

    conveyed: np.ndarray
    speed: np.ndarray
    residence: np.ndarray
    bed_depth: np.ndarray
    peak_bed_depth: np.ndarray
    layer: np.ndarray
    rate_in: np.ndarray
    rate_through: np.ndarray
    rate_over_end: np.ndarray

    @property
    def partition(self) -> np.ndarray:
        """Return the fraction of each class's inflow that passes the screen (P, classes)."""
        with np.errstate(invalid='ignore', divide='ignore'):
            share = self.rate_through / self.rate_in
        return np.where(self.rate_in > 0.0, share, 0.0)

    @property
    def crowded(self) -> np.ndarray:
        """Return where the bed is deeper than a layer somewhere on the deck (P,)."""
        return self.peak_bed_depth > self.layer


@dataclass
class Flow:
    """The three trays' flows and the three products per operating point."""

    trays: dict[str, TrayFlow]
    feed_rate: np.ndarray

    def product(self, tray: str) -> np.ndarray:
        """Return the product a tray delivers over its end, per class (P, classes) [kg/s]."""
        return self.trays[tray].rate_over_end


class MaterialFlow:
    """The flow through the three decks of a material: steady (offline) and stepped (live)."""

    def __init__(self, material: Material, decks: dict[str, Deck], cells: int = CELLS):
        self.material = material
        self.decks = decks
        self.cells = cells
        centring = self_centring(material.friction, material.rolling_friction,
                                 LAYER_ROLLING_HINDRANCE)
        self._rate_per_trial = {tray: passage_rate_per_trial(decks[tray].screen, material.sizes,
                                                             centring) for tray in TRAYS}
        self._per_metre_slid = {tray: sliding_capture(decks[tray].screen, material.sizes,
                                                      centring) for tray in TRAYS}
        # blinding: the open area each kg of a class lodged in a cell's openings takes, as a
        # share of the cell's open area (times the material's blinding)
        particle_mass = material.particle_density * math.pi / 6.0 * material.sizes ** 3
        self._blinds = {}
        for tray in TRAYS:
            deck = decks[tray]
            open_area = deck.screen.open_area * deck.width * deck.length / cells
            weight = (material.blinding * lodged_area(deck.screen, material.sizes)
                      / particle_mass / max(open_area, 1e-300))
            self._blinds[tray] = weight if np.any(weight > 0.0) else None
        # a cell's bed depth per kg it holds
        self._per_depth = {tray: 1.0 / (material.bulk_density * decks[tray].width
                                        * decks[tray].length / cells) for tray in TRAYS}
        # where on the deck below each cell's passage lands: a matrix (cells below, cells
        # above) of ones, so that landing is one product for the steady and the stepped model
        self._landing = {}
        for above, below in zip(CASCADE, CASCADE[1:]):
            centres = (np.arange(cells) + 0.5) * decks[above].length / cells
            target = np.minimum((centres / (decks[below].length / cells)).astype(int), cells - 1)
            matrix = np.zeros((cells, cells))
            matrix[target, np.arange(cells)] = 1.0
            self._landing[below] = matrix

    def landed(self, below: str, passed: np.ndarray) -> np.ndarray:
        """Return what lands on each cell of tray ``below`` from what passed each cell above.

        ``passed`` (..., cells, classes) [kg/s]; the same shape back.
        """
        return self._landing[below] @ passed

    def rate_constants(self, tray: str, conveying: DeckConveying) -> np.ndarray:
        """Return each class's passage rate at the screen, k_i [1/s], per point (P, classes).

        Landings with Gaudin's law, sliding with the holes the particle's path sweeps
        (:mod:`shaker_twin.model.material.screening`).
        """
        if self.decks[tray].screen.is_plain:
            return np.zeros((len(conveying.speed), len(self.material.sizes)))
        return (conveying.landings[:, None] * self._rate_per_trial[tray][None, :]
                + conveying.sliding[:, None] * self._per_metre_slid[tray][None, :])

    def passing_share(self, tray: str, mass) -> np.ndarray:
        """Return the share of each cell's k_i * M_i that passes: at the screen, and open.

        ``mass`` (..., classes) [kg] in one cell; the shares have its shape, per class. At the
        screen: ``phi_i`` (module doc). Open: ``1 - B``, B the share of the open area the
        particles lodged in the openings take, ``1 - exp(-c)``, c the area the lodging
        particles at the screen cover over the cell's open area, times ``material.blinding``
        (:func:`~shaker_twin.model.material.screening.lodged_area`).
        """
        mass = np.asarray(mass, dtype=np.float64)
        rows = np.ascontiguousarray(mass.reshape(-1, mass.shape[-1]))
        shares = cell_shares(rows, self.material.sizes, self._per_depth[tray],
                             self._blind_weights(tray), self.blinds(tray),
                             float(self.material.stratification))
        return shares.reshape(mass.shape)

    def passing_rates(self, tray: str, mass, constants) -> np.ndarray:
        """Return each class's passage rate [1/s] in cells holding ``mass`` (..., classes).

        ``constants`` are the k_i at the screen (:meth:`rate_constants`, broadcast against the
        cells). The share at the screen and open (:meth:`passing_share`) scales them, and in a
        bed deeper than a layer the fines must first reach the screen (stratification,
        Soldinger's two steps in series): ``k s / (1 + k s tau_i)``, ``tau_i`` the
        material's percolation time per layer times the layers above the screen's, times
        ``d_i / lambda`` (a smaller particle sifts down sooner). No delay in a monolayer.
        """
        mass = np.asarray(mass, dtype=np.float64)
        rows = np.ascontiguousarray(mass.reshape(-1, mass.shape[-1]))
        constants = np.ascontiguousarray(np.broadcast_to(constants, mass.shape).reshape(
            rows.shape), dtype=np.float64)
        rates = cell_rates(rows, constants, self.material.sizes, self._per_depth[tray],
                           self._blind_weights(tray), self.blinds(tray),
                           float(self.material.stratification),
                           float(self.material.percolation_time))
        return rates.reshape(mass.shape)

    def blinds(self, tray: str) -> bool:
        """Return whether particles can lodge in this tray's openings and blind them."""
        return self._blinds[tray] is not None

    def _blind_weights(self, tray: str) -> np.ndarray:
        weights = self._blinds[tray]
        return weights if weights is not None else np.zeros(len(self.material.sizes))

    def bed(self, tray: str, mass) -> tuple[np.ndarray, np.ndarray]:
        """Return the bed depth [m] and a layer's thickness [m] of cells holding ``mass``.

        ``mass`` (..., classes) [kg] in one cell; the layer is the mass-mean size there.
        """
        total = np.sum(mass, axis=-1)
        depth = total * self._per_depth[tray]
        with np.errstate(invalid='ignore', divide='ignore'):
            layer = np.where(total > 0.0, (mass @ self.material.sizes) / total,
                             self.material.sizes[0])
        return depth, layer

    def steady(self, feed_rate, conveying: dict[str, DeckConveying]) -> Flow:
        """Return the steady flows at each operating point (feed rates (P,), conveying (P,)).

        A tray that does not convey (speed below :data:`MIN_CONVEYING_SPEED`) has no steady
        state: its flows are zero and ``conveyed`` False; the trays below it get nothing.
        """
        feed_rate = np.atleast_1d(np.asarray(feed_rate, dtype=np.float64))
        fractions = self.material.mass_fractions
        points, classes = len(feed_rate), len(fractions)
        source = np.zeros((points, self.cells, classes))
        source[:, 0, :] = feed_rate[:, None] * fractions[None, :]
        trays = {}
        for tray in CASCADE:
            deck = self.decks[tray]
            speed = np.broadcast_to(conveying[tray].speed, (points,)).astype(np.float64)
            conveyed = speed >= MIN_CONVEYING_SPEED
            moving = np.where(conveyed, speed, 1.0)
            cell_time = (deck.length / self.cells) / moving          # residence in one cell
            constants = self.rate_constants(tray, conveying[tray])
            # the cells one after the other, each a small fixed point (compiled: cascade.py)
            passed, flowing, depth_sum, peak, peak_layer = steady_deck(
                np.ascontiguousarray(source), np.ascontiguousarray(cell_time),
                np.ascontiguousarray(constants, dtype=np.float64), self.material.sizes,
                self._per_depth[tray], self._blind_weights(tray), self.blinds(tray),
                float(self.material.stratification), float(self.material.percolation_time),
                STEADY_ROUNDS)
            passed = np.where(conveyed[:, None, None], passed, 0.0)
            trays[tray] = TrayFlow(
                conveyed, speed, np.where(conveyed, deck.length / moving, math.inf),
                np.where(conveyed, depth_sum / self.cells, 0.0), np.where(conveyed, peak, 0.0),
                peak_layer, source.sum(axis=1), passed.sum(axis=1),
                np.where(conveyed[:, None], flowing, 0.0))
            below = CASCADE.index(tray) + 1
            if below < len(CASCADE):
                source = self.landed(CASCADE[below], passed)
        return Flow(trays, feed_rate)


class FlowState:
    """The material on the three decks over time, for one machine (the live node's model).

    Holds each deck's mass per cell and class; :meth:`step` moves it on by a time step at the
    current feed rate and conveying. Its fixed point is :meth:`MaterialFlow.steady`.
    """

    def __init__(self, flow: MaterialFlow):
        self.flow = flow
        classes = len(flow.material.sizes)
        self.mass = {tray: np.zeros((flow.cells, classes)) for tray in TRAYS}
        self.rates = {tray: {'in': np.zeros(classes), 'through': np.zeros(classes),
                             'over_end': np.zeros(classes)} for tray in TRAYS}

    def step(self, duration: float, feed_rate: float,
             conveying: dict[str, DeckConveying]) -> None:
        """Advance by ``duration`` [s] with this feed rate and the trays' conveying (P = 1).

        Explicit steps, each short enough that no cell empties more than half its content in
        one (a tray that does not convey keeps its material: it piles up).
        """
        flow = self.flow
        classes = len(flow.material.sizes)
        constants = {tray: flow.rate_constants(tray, conveying[tray])[0] for tray in TRAYS}
        speeds = {tray: max(float(conveying[tray].speed[0]), 0.0) for tray in TRAYS}
        fastest = max(max(speeds[tray] / (flow.decks[tray].length / flow.cells),
                          float(np.max(constants[tray], initial=0.0))) for tray in TRAYS)
        count = max(1, int(math.ceil(duration * fastest / 0.5)))
        dt = duration / count
        totals = {tray: {key: np.zeros(classes) for key in ('in', 'through', 'over_end')}
                  for tray in TRAYS}
        feed = feed_rate * flow.material.mass_fractions
        for _ in range(count):
            source = np.zeros((flow.cells, classes))
            source[0] = feed
            for tray in CASCADE:
                mass = self.mass[tray]
                cell_length = flow.decks[tray].length / flow.cells
                passing = flow.passing_rates(tray, mass, constants[tray][None, :]) * mass
                moving = mass * (speeds[tray] / cell_length)
                arriving = np.zeros_like(mass)
                arriving[1:] = moving[:-1]
                self.mass[tray] = mass + dt * (source + arriving - moving - passing)
                totals[tray]['in'] += dt * source.sum(axis=0)
                totals[tray]['through'] += dt * passing.sum(axis=0)
                totals[tray]['over_end'] += dt * moving[-1]
                below = CASCADE.index(tray) + 1
                if below < len(CASCADE):
                    source = flow.landed(CASCADE[below], passing)
        for tray in TRAYS:
            for key in totals[tray]:
                self.rates[tray][key] = totals[tray][key] / duration

    def snapshot(self, tray: str, conveying: DeckConveying) -> TrayFlow:
        """Return a deck's state now as a :class:`TrayFlow` of one point (its verdict's input).

        The rates are the means over the last :meth:`step`.
        """
        depth, layer = self.flow.bed(tray, self.mass[tray])
        deepest = int(np.argmax(depth))
        speed = np.asarray(conveying.speed, dtype=np.float64)[:1]
        conveyed = speed >= MIN_CONVEYING_SPEED
        rates = self.rates[tray]
        return TrayFlow(conveyed, speed,
                        np.where(conveyed, self.flow.decks[tray].length
                                 / np.where(conveyed, speed, 1.0), math.inf),
                        np.array([float(np.mean(depth))]), np.array([float(depth[deepest])]),
                        np.array([float(layer[deepest])]), rates['in'][None, :],
                        rates['through'][None, :], rates['over_end'][None, :])

    def layer_share(self, tray: str) -> float:
        """Return the share of the deck's mean bed a layer is now (:func:`layer_share`).

        The layer is the mass-mean particle size over the deck.
        """
        depth, layer = self.flow.bed(tray, self.mass[tray])
        held = self.mass[tray].sum(axis=1)
        total = float(held.sum())
        mean_layer = float(layer @ held / total) if total > 0.0 else float(layer[0])
        return float(layer_share(float(np.mean(depth)), mean_layer))

    def bed_depth(self, tray: str) -> float:
        """Return the mean bed depth on a deck now [m]."""
        depth, _ = self.flow.bed(tray, self.mass[tray])
        return float(np.mean(depth))

    def held(self, tray: str) -> float:
        """Return the mass on a deck now [kg]."""
        return float(np.sum(self.mass[tray]))
