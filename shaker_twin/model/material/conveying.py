# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Material conveying on a vibrating deck: throw number, regime, and conveying speed.

A deck at angle alpha (rising along +x) vibrates along a line at angle beta from the deck
(measured from the deck's +x direction to the line's upward-pointing direction, 0..pi) with
amplitude A at frequency f. Material lies on it under gravity g0. The classical figures:

- machine index ``K = A omega**2 / g0``: peak deck acceleration in g;
- throw number ``Gamma = A omega**2 sin(beta) / (g0 cos(alpha))``: the material leaves the deck
  when the deck's downward normal acceleration exceeds the normal component of gravity, which
  happens once Gamma > 1;
- the regimes: ``rest`` (no relative motion), ``sliding`` (Gamma <= 1 but friction cannot hold
  the material at some phase), ``throwing`` (one hop per cycle, 1 < Gamma <= sqrt(1 + pi**2)
  = 3.30) and ``beyond one hop`` (each flight lasts longer than a period).

From the actual hinge motion (:func:`motions_conveying`), A and beta are the half stroke and the
slope of the hinge path's principal axis, and K and Gamma are the peak acceleration along that
axis and the peak downward deck-normal acceleration, in g -- what the harmonic formulas above
give for a sinusoid, and what actually decides lift-off for the linkage's slightly
non-sinusoidal motion (its upper tray: Gamma 1.19 from the peak against 1.28 from A and beta at
10 Hz). Gamma is also the monitor's throw number.

Two predictions of the mean conveying speed along the deck (positive towards +x):

- ideal adhesion (VDI 2333): the material sticks to the deck until lift-off at sin(theta) =
  1/Gamma, flies for a fraction n of a period with
  ``Gamma**2 = 1 + ((2 pi**2 n**2 + cos 2 pi n - 1) / (2 pi n - sin 2 pi n))**2``, and lands
  without bounce or slip: ``v = g0 n**2 cos(alpha) (cot(beta) - tan(alpha)) / (2 f)``. Zero
  when the material is not thrown (it assumes no sliding), undefined beyond one hop.
- a point mass (after Sloot & Kruyt 1996) driven by the deck's computed motion through rest,
  slide and flight under Coulomb friction with one coefficient mu (static = kinetic). Landing
  law: the normal impact is fully plastic (no bounce, as for bulk material), and its impulse
  P brings at most mu P of tangential impulse, so the slip speed drops by up to mu times the
  impact's normal speed and never reverses. As mu grows the point mass sticks, stops dead on
  landing, and tends to the ideal-adhesion speed.

The point-mass speed is not bounded by the ideal one. In the worked case of the tests it rises
with mu up to about 1: below about 0.6 it is slower than ideal adhesion (the material slips
back while the deck pushes forward), above that faster (it goes on sliding forward after
landing, and slides forward just before lift-off while the unloading deck decelerates). Beyond
mu = 1 it falls back towards the ideal speed from above.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np

from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY

#: Where the one-hop regime ends: the flight lasts a whole period at Gamma = sqrt(1 + pi**2).
ONE_HOP_LIMIT = math.sqrt(1.0 + math.pi ** 2)
REST, SLIDING, THROWING, BEYOND_ONE_HOP = 'rest', 'sliding', 'throwing', 'beyond one hop'
REGIMES = (REST, SLIDING, THROWING, BEYOND_ONE_HOP)
#: The regime below lift-off when friction is not known (rest or sliding).
NOT_THROWN = 'not thrown'

#: The point-mass model: steps per cycle, cycles to settle, cycles averaged. Lift-off, landing
#: and the end of a slide fall on step boundaries, so the error falls with the step: at 1440
#: steps the speed is typically within 0.5 % (at worst about 2 %, for slow sliding) of 11 520
#: steps (test_conveying checks the worked case against 5760).
STEPS_PER_CYCLE = 1440
SETTLE_CYCLES = 2
MEASURED_CYCLES = 4
#: The point mass starts at rest on the deck and settles at a rate set by friction (slowly for
#: small mu); windows of MEASURED_CYCLES are run until two in a row agree to this relative
#: tolerance (or 0.1 mm/s), for every case, or until MAX_CYCLES.
SETTLED_TOLERANCE = 1e-3
MAX_CYCLES = 200
#: A particle that bounces hops chaotically: no two windows agree to SETTLED_TOLERANCE, so it
#: is judged on its running mean since settling, which must move by less than this.
BOUNCING_TOLERANCE = 1e-3
#: A landing counts as a screening trial (a particle placed anew over the openings) after a
#: flight of at least this share of a period; a rebound's micro-hops land where they left.
TRIAL_FLIGHT_SHARE = 0.05


#: Neighbours hinder rolling: two spheres side by side that roll the same way rub where they
#: touch, so a particle in a layer rolls against an effective resistance
#: ``mu_r + hindrance * (mu - mu_r)``. The hindrance is fitted to the one-layer DEM runs with
#: rotation free, on the runs not held out (``python -m benchmarks.dem.compare --fit``;
#: docs/material.md, "Checked against DEM"). A layer lands with the material's restitution.
LAYER_ROLLING_HINDRANCE = 0.1
#: A bed of particles that roll rides on its bottom layer as a load rides on rollers. A sphere
#: between the deck and the bed above it holds the bed's traction, up to
#: ``BED_ROLLING_CONTACTS * mu_r * N`` (its rolling resistance at both contacts), before it
#: rolls; the bed needs up to ``mu * N`` to follow the deck. Where the rollers hold it
#: (``2 mu_r >= mu``: crushed stone, gravel) the bed above conveys as a sliding bed; where they
#: roll (beads, pellets) the DEM beds above the bottom layer hardly move on a deck that does
#: not throw, whatever the small traction they get (docs/material.md, "Checked against DEM").
#: Between the two the share carried is ``min(1, 2 mu_r / mu) ** BED_CARRIED_EXPONENT``: the
#: fitted runs are free beads (0) and gravel (1), which do not decide the exponent; 4 is
#: chosen with the pellets' beds (0.29, carried 0.007) in view, so those are no independent
#: check of it. A thrown bed leaves the rollers at every hop and lands as a bed: plastically,
#: at the full friction.
BED_ROLLING_CONTACTS = 2.0
BED_CARRIED_EXPONENT = 4.0


def effective_rolling_friction(friction, rolling_friction, hindrance: float):
    """Return the rolling resistance a particle meets among others in a layer."""
    friction = np.asarray(friction, dtype=np.float64)
    rolling = np.minimum(np.asarray(rolling_friction, dtype=np.float64), friction)
    return rolling + hindrance * (friction - rolling)


def bed_carried_share(friction, rolling_friction) -> np.ndarray:
    """Return the share of a sliding bed's conveying that a bed on rolling particles keeps.

    1 where the rolling resistance holds the bed on its bottom layer, towards 0 for free
    spheres (:data:`BED_CARRIED_EXPONENT`); on a deck that does not throw the bed.
    """
    friction = np.asarray(friction, dtype=np.float64)
    with np.errstate(invalid='ignore', divide='ignore'):
        held = np.where(friction > 0.0, BED_ROLLING_CONTACTS
                        * np.asarray(rolling_friction, dtype=np.float64) / friction, 1.0)
    return np.minimum(held, 1.0) ** BED_CARRIED_EXPONENT


def flight_fraction(throw_number) -> np.ndarray:
    """Return the one-hop flight time in periods, n, for throw numbers (array or scalar).

    0 where Gamma <= 1 (no flight); NaN beyond :data:`ONE_HOP_LIMIT` (no single hop). Solved by
    bisection of the VDI 2333 relation, which rises monotonically in n over (0, 1].
    """
    gamma = np.atleast_1d(np.asarray(throw_number, dtype=np.float64))
    target = np.sqrt(np.maximum(gamma * gamma - 1.0, 0.0))
    low, high = np.zeros_like(gamma), np.ones_like(gamma)
    for _ in range(60):  # halves the bracket to below 1e-18
        middle = 0.5 * (low + high)
        angle = 2.0 * math.pi * middle
        with np.errstate(invalid='ignore', divide='ignore'):
            value = (0.5 * angle * angle + np.cos(angle) - 1.0) / (angle - np.sin(angle))
        # near n = 0 the quotient cancels to nothing; its series there is angle / 4
        value = np.where(angle < 1e-3, 0.25 * angle, value)
        below = value < target
        low = np.where(below, middle, low)
        high = np.where(below, high, middle)
    n = 0.5 * (low + high)
    n = np.where(gamma <= 1.0, 0.0, n)
    return np.where(gamma > ONE_HOP_LIMIT, np.nan, n)


def ideal_speed(throw_number, vibration_angle, deck_angle, frequency_hz) -> np.ndarray:
    """Return the ideal-adhesion conveying speed [m/s] (VDI 2333), positive towards +x.

    Arrays or scalars, broadcast together; 0 without throw, NaN beyond one hop.
    """
    n = flight_fraction(throw_number)
    deck = np.asarray(deck_angle, dtype=np.float64)
    return STANDARD_GRAVITY * n * n * np.cos(deck) * (
        1.0 / np.tan(vibration_angle) - np.tan(deck)) / (2.0 * np.asarray(frequency_hz))


def regime(throw_number: float, slides: bool | None = None) -> str:
    """Return the regime for a throw number and whether friction lets the material slide.

    ``slides`` None (friction not known): :data:`NOT_THROWN` below lift-off.
    """
    if throw_number > ONE_HOP_LIMIT:
        return BEYOND_ONE_HOP
    if throw_number > 1.0:
        return THROWING
    if slides is None:
        return NOT_THROWN
    return SLIDING if slides else REST


def _slides(tangential: np.ndarray, normal: np.ndarray, deck_angle, friction) -> np.ndarray:
    # per case: does holding the material at some phase take more friction than mu N gives?
    g_t = STANDARD_GRAVITY * np.sin(deck_angle)
    g_n = STANDARD_GRAVITY * np.cos(deck_angle)
    needed = np.abs(tangential + np.reshape(g_t, (-1, 1)))
    available = np.reshape(friction, (-1, 1)) * (normal + np.reshape(g_n, (-1, 1)))
    return np.any(needed > available, axis=1)


class ParticleRun(NamedTuple):
    """What :func:`simulate_particle` measured, per case, once settled.

    ``speed``: the mean conveying speed along the deck [m/s]; ``airborne``: the fraction of
    time in flight; ``sliding``: the path travelled over the deck in contact, per second [m/s]
    (sliding or rolling: how many openings of a screen a particle passes over); ``landings``:
    landings per second [1/s] (one per hop, more where the particle bounces).
    """

    speed: np.ndarray
    airborne: np.ndarray
    sliding: np.ndarray
    landings: np.ndarray


def simulate_particle(tangential: np.ndarray, normal: np.ndarray, frequency_hz, deck_angle,
                      friction, rolling_friction=math.inf, restitution=0.0,
                      steps_per_cycle: int = STEPS_PER_CYCLE,
                      settle_cycles: int = SETTLE_CYCLES,
                      measured_cycles: int = MEASURED_CYCLES,
                      max_cycles: int = MAX_CYCLES) -> ParticleRun:
    """Run the point-mass model (module doc) for several decks at once.

    ``tangential`` and ``normal`` (cases, M) are the deck's acceleration along and normal to it
    [m/s^2] at M instants uniform over one period, starting at phase 0; ``frequency_hz``,
    ``deck_angle`` [rad], ``friction``, ``rolling_friction`` and ``restitution`` are per case
    (or scalars). Where ``rolling_friction >= friction`` the particle never rolls (the rolling
    resistance always outweighs the friction's torque): the sliding point mass, exactly.
    Below it, a solid sphere that rolls when the contact lets it
    (:func:`~shaker_twin.model.material.particle.rolling_contact_step`).
    ``restitution`` is the landing's normal restitution: 0 lands plastically, more bounces
    (the tangential impulse of a landing is bounded by friction times the whole normal impulse,
    ``(1 + e)`` times the impact speed). Returns a :class:`ParticleRun`, each figure over the
    last ``measured_cycles`` once settled (see :data:`SETTLED_TOLERANCE`).
    """
    # compiled with numba, loaded here: the figures above (the monitor's throw number, the
    # sweep's regimes) need no compiler, and a process that only uses them saves some 40 MiB
    from shaker_twin.model.material.particle import run_particles
    tangential, normal = np.atleast_2d(tangential), np.atleast_2d(normal)
    cases, samples = tangential.shape
    # deck acceleration mid-step, resampled to the step grid (periodic linear interpolation)
    grid = (np.arange(steps_per_cycle) + 0.5) * samples / steps_per_cycle
    lower = np.floor(grid).astype(int)
    weight = grid - lower
    upper = (lower + 1) % samples
    lower %= samples
    a_t = tangential[:, lower] * (1.0 - weight) + tangential[:, upper] * weight
    a_n = normal[:, lower] * (1.0 - weight) + normal[:, upper] * weight
    shape = (cases,)
    deck_angle = np.broadcast_to(np.asarray(deck_angle, dtype=np.float64), shape)
    mu = np.broadcast_to(np.asarray(friction, dtype=np.float64), shape)
    mu_r = np.minimum(np.broadcast_to(np.asarray(rolling_friction, dtype=np.float64), shape), mu)
    bounce = np.broadcast_to(np.asarray(restitution, dtype=np.float64), shape)
    g_t = STANDARD_GRAVITY * np.sin(deck_angle)
    g_n = STANDARD_GRAVITY * np.cos(deck_angle)
    # relative to the deck: push = what makes the material slip back (tangential inertia and
    # gravity), support = the normal force per unit mass while in contact
    # rows are cases, each a cycle of steps (contiguous per case: each runs on its own)
    push = np.ascontiguousarray(-(a_t + g_t[:, None]))
    support = np.ascontiguousarray(a_n + g_n[:, None])
    dt = 1.0 / (np.broadcast_to(np.asarray(frequency_hz, dtype=np.float64), shape)
                * steps_per_cycle)
    # writable copies: the compiled kernel has one signature, for writable arrays
    figures = run_particles(push, support, np.array(dt, dtype=np.float64),
                            np.array(mu, dtype=np.float64), np.array(mu_r, dtype=np.float64),
                            np.array(bounce, dtype=np.float64), steps_per_cycle,
                            settle_cycles, measured_cycles, max_cycles, SETTLED_TOLERANCE,
                            BOUNCING_TOLERANCE, TRIAL_FLIGHT_SHARE)
    return ParticleRun(*figures)


@dataclass(frozen=True)
class Conveying:
    """A tray's conveying figures at one crank frequency (angles in degrees).

    ``ideal_speed`` and ``particle_speed`` [m/s] are positive towards +x along the deck;
    ``ideal_speed`` is None beyond one hop. ``particle_flight_fraction`` is the share of time
    the point mass is airborne (compare with ``flight_fraction``, the ideal one-hop n).
    """

    frequency_hz: float
    amplitude: float
    vibration_angle: float
    machine_index: float
    throw_number: float
    regime: str
    flight_fraction: float | None
    ideal_speed: float | None
    particle_speed: float
    particle_flight_fraction: float

    def as_dict(self) -> dict:
        """Return the figures as plain Python values."""
        return dict(self.__dict__)


def _optional(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


@dataclass(frozen=True)
class DeckMotion:
    """A deck's periodic motion over one turn, at samples uniform in crank angle from phase 0.

    ``position`` (M, 2) is the path [m] (x, z), ``unit_acceleration`` (M, 2) the acceleration
    at a crank speed of 1 rad/s (at omega it is omega**2 times this, exactly, at constant
    speed), ``deck_angle`` the deck's inclination [rad].
    """

    position: np.ndarray
    unit_acceleration: np.ndarray
    deck_angle: float = 0.0


def motions_conveying(motions: list[DeckMotion], frequencies, friction: float,
                      rolling_friction: float = 1.0,
                      restitution: float = 0.0) -> list[list[Conveying]]:
    """Return, per deck motion, its conveying figures at each constant crank frequency.

    One point-mass run covers every motion and frequency (its cost is per step, not per case).
    A particle that rolls or bounces does so as in a layer (:data:`LAYER_ROLLING_HINDRANCE`).
    """
    frequencies = np.atleast_1d(np.asarray(frequencies, dtype=np.float64))
    omega_sq = (2.0 * math.pi * frequencies) ** 2
    figures = []
    tangential_parts: list[np.ndarray] = []
    normal_parts: list[np.ndarray] = []
    angle_parts: list[np.ndarray] = []
    for motion in motions:
        alpha = motion.deck_angle
        centred = motion.position - motion.position.mean(axis=0)
        eigenvalues, eigenvectors = np.linalg.eigh(centred.T @ centred)
        line = eigenvectors[:, np.argmax(eigenvalues)]
        if line[1] < 0.0 or (line[1] == 0.0 and line[0] < 0.0):
            line = -line  # the upward-pointing direction
        tangent = np.array([math.cos(alpha), math.sin(alpha)])
        deck_normal = np.array([-math.sin(alpha), math.cos(alpha)])
        unit_tangential = motion.unit_acceleration @ tangent
        unit_normal = motion.unit_acceleration @ deck_normal
        figures.append((
            0.5 * float(np.ptp(centred @ line)),
            math.atan2(float(deck_normal @ line), float(tangent @ line)),
            omega_sq * float(np.max(np.abs(motion.unit_acceleration @ line))) / STANDARD_GRAVITY,
            omega_sq * float(np.max(-unit_normal)) / (STANDARD_GRAVITY * math.cos(alpha))))
        tangential_parts.append(omega_sq[:, None] * unit_tangential[None, :])
        normal_parts.append(omega_sq[:, None] * unit_normal[None, :])
        angle_parts.append(np.full(frequencies.shape, alpha))
    deck_angles = np.concatenate(angle_parts)
    tangential, normal = np.concatenate(tangential_parts), np.concatenate(normal_parts)
    slides = _slides(tangential, normal, deck_angles, friction)
    rolling = effective_rolling_friction(friction, rolling_friction, LAYER_ROLLING_HINDRANCE)
    particle, airborne, _, _ = simulate_particle(tangential, normal,
                                                 np.tile(frequencies, len(motions)),
                                                 deck_angles, friction, rolling, restitution)
    results = []
    for index, (amplitude, vibration_angle, machine_index, throw_number) in enumerate(figures):
        cases = slice(index * len(frequencies), (index + 1) * len(frequencies))
        n = flight_fraction(throw_number)
        speed = ideal_speed(throw_number, vibration_angle, motions[index].deck_angle,
                            frequencies)
        results.append([
            Conveying(float(f), amplitude, math.degrees(vibration_angle), float(k), float(gamma),
                      regime(float(gamma), bool(slide)), _optional(fraction), _optional(v),
                      float(p), float(air))
            for f, k, gamma, slide, fraction, v, p, air in zip(
                frequencies, machine_index, throw_number, slides[cases], n, speed,
                particle[cases], airborne[cases])])
    return results


def harmonic_motion(amplitude: float, vibration_angle: float, deck_angle: float = 0.0,
                    samples: int = 3600) -> DeckMotion:
    """Return a sinusoidal deck motion of ``amplitude`` [m] along a line.

    The line is at ``vibration_angle`` from the deck [rad]; for checks against the classical
    formulas and for decks driven by other means than this linkage.
    """
    phase = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    direction = np.array([math.cos(deck_angle + vibration_angle),
                          math.sin(deck_angle + vibration_angle)])
    position = amplitude * np.sin(phase)[:, None] * direction
    return DeckMotion(position, -position, deck_angle)


def harmonic_conveying(amplitude: float, frequency_hz: float, vibration_angle: float,
                       deck_angle: float = 0.0, friction: float = 0.5) -> Conveying:
    """Return the conveying figures of a sinusoidal deck motion (angles in radians).

    Here K and Gamma are exactly ``A omega**2 / g0`` and ``K sin(beta) / cos(alpha)``.
    """
    motion = harmonic_motion(amplitude, vibration_angle, deck_angle)
    return motions_conveying([motion], frequency_hz, friction)[0][0]
