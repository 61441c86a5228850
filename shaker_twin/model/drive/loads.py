# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Drive dynamics: what the moving masses ask of the crank and put on the frame.

The mechanism has one degree of freedom, the crank angle phi. Every moving body's centre of
mass c and angle theta are functions of phi alone, so with the geometric derivatives
c' = dc/dphi, c'' = d2c/dphi2 (exact, from the kinematics) its velocity is ``omega c'`` and its
acceleration ``epsilon c' + omega**2 c''``. Then the kinetic energy is ``J omega**2 / 2`` with the
generalised inertia ``J = sum(m |c'|**2 + I theta'**2)``, the potential energy
``V = g0 sum(m c_z)``, and the crank torque, by virtual power, is

    T = J epsilon + H omega**2 + V',     H = dJ/dphi / 2 = sum(m c'.c'' + I theta' theta'')

which is ``(sum(m a.v + I alpha theta_dot) + g0 sum(m v_z)) / omega`` -- the virtual-power form --
without the division, so it also holds at rest (the static torque against gravity). By
construction ``T omega = d(kinetic + potential)/dt``; the tests check that to round-off.

The frame takes the reactions: the dynamic shaking force ``-sum(m a)`` and the shaking moment
about the crank pivot O, ``-sum(m c x a + I alpha)`` (the static weight ``-M g0 z`` and its
moment are constant and left out).

What is modelled: each tray as a translating rigid body (it is on parallel guides) whose mass
acts at its hinge -- the paper gives no tray geometry, so the trays' share of the moment takes the
hinge as their centre of mass; optionally the connecting rod AB, the rocker (one straight rod from
C through F to K) and the upper guide LQ as uniform slender rods, and the crank's rotating
inertia (balanced about O). Not modelled: joint friction, the conveyed material's impacts, the
motor's own dynamics -- so at a steady speed the cycle's mean power is zero up to round-off,
and a real drive's mean power is its losses, which this model does not know.

The paper gives no masses: :data:`DYNAMICS_PARAMETERS` ships example values, labelled as such.
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping

import numpy as np

from shaker_twin.model.errors import ModelError
from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY
from shaker_twin.model.mechanism.geometry import TRAY_HINGES, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.schema import ParameterSpec, values_from

#: Example tray masses [kg], with their load: the paper gives none. Set your rig's own.
EXAMPLE_TRAY_MASSES = {'lower': 6.0, 'intermediate': 4.0, 'upper': 2.0}

#: The masses of the moving parts. Trays are required (example values by default); the links
#: and the crank's inertia are optional (0: left out).
DYNAMICS_PARAMETERS: tuple[ParameterSpec, ...] = tuple(
    ParameterSpec(f'trays.{tray}.mass', EXAMPLE_TRAY_MASSES[tray], 'kg',
                  f'mass of the {tray} tray with its load (an example value: the paper gives '
                  f'none)', minimum=0.0, maximum=1e4)
    for tray in TRAYS) + (
    ParameterSpec('links.connecting_rod.mass', 0.0, 'kg', 'mass of the connecting rod AB, as a '
                  'uniform slender rod (0: left out)', minimum=0.0, maximum=1e4),
    ParameterSpec('links.rocker.mass', 0.0, 'kg', 'mass of the rocker C-F-K, as one uniform '
                  'slender rod from C to K (0: left out)', minimum=0.0, maximum=1e4),
    ParameterSpec('links.upper_guide.mass', 0.0, 'kg', 'mass of the upper guide LQ, as a uniform '
                  'slender rod (0: left out)', minimum=0.0, maximum=1e4),
    ParameterSpec('links.crank.inertia', 0.0, 'kg m^2', 'moment of inertia of the crank and '
                  'what turns with it (rotor, flywheel) about O, balanced (0: left out)',
                  minimum=0.0, maximum=1e4),
)


class DynamicsError(ModelError):
    """Masses that the model cannot use; the message names the parameter."""


@dataclass(frozen=True)
class MassModel:
    """The moving masses [kg] and the crank's inertia [kg m^2]; see the module doc."""

    tray_masses: tuple[float, ...] = tuple(EXAMPLE_TRAY_MASSES[t] for t in TRAYS)
    connecting_rod_mass: float = 0.0
    rocker_mass: float = 0.0
    upper_guide_mass: float = 0.0
    crank_inertia: float = 0.0

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> 'MassModel':
        """Build from ``trays.<tray>.mass`` and ``links.*`` parameters (absent: the defaults).

        Raises :class:`DynamicsError` naming the parameter whose value is not usable.
        """
        try:
            values = values_from(DYNAMICS_PARAMETERS, parameters)
        except ValueError as error:
            raise DynamicsError(str(error)) from None
        for name, value in values.items():
            if not math.isfinite(value):
                raise DynamicsError(f'{name} must be finite, got {value!r}')
        return cls(tuple(values[f'trays.{tray}.mass'] for tray in TRAYS),
                   values['links.connecting_rod.mass'], values['links.rocker.mass'],
                   values['links.upper_guide.mass'], values['links.crank.inertia'])

    def tray_mass(self, tray: str) -> float:
        """Return the mass of tray ``tray`` [kg]."""
        return self.tray_masses[TRAYS.index(tray)]


def _cross(a_x, a_z, b_x, b_z):
    # the planar cross product, positive from x towards z (the crank's sense of rotation)
    return a_x * b_z - a_z * b_x


class DriveModel:
    """The loads of one linkage and set of masses, per crank sample.

    :meth:`loads` takes arrays (vectorised); :meth:`loads_sample` one sample in plain floats, for
    the live node. Both run the same arithmetic (:meth:`_terms`), so they agree exactly.
    """

    def __init__(self, linkage: Linkage, masses: MassModel):
        self.linkage = linkage
        self.masses = masses
        g = linkage.geometry
        self._gains = linkage.hinge_gains
        self._rocker_length_sq = g.l_cf * g.l_cf
        # the rocker's centre of mass, on the line C-F-K, as a multiple of (C - F)
        self._rocker_com = (g.l_cf - g.l_kf) / (2.0 * g.l_cf)
        self._inertias = {  # about each rod's centre of mass
            'connecting_rod': masses.connecting_rod_mass * g.l_ab ** 2 / 12.0,
            'rocker': masses.rocker_mass * (g.l_cf + g.l_kf) ** 2 / 12.0,
            'upper_guide': masses.upper_guide_mass * g.l_lq ** 2 / 12.0,
        }
        # Every body but the connecting rod follows B: its centre of mass is offset + k B, so
        # c' = k B' and c'' = k B''. Their sums over the bodies then collapse into the constants
        # below (per sample a handful of products instead of a loop over the bodies).
        followers = []   # (mass, k, offset)
        for tray, mass in zip(TRAYS, masses.tray_masses):
            gain, offset = self._gains[TRAY_HINGES[tray]]
            followers.append((mass, gain, offset))
        # the rocker turns about F with C = B - (l_bc, 0); its centre lies on C-F-K at
        # F + s (C - F); the upper guide LQ stays parallel to F - C, its centre halfway to Q
        s = self._rocker_com
        followers.append((masses.rocker_mass, s,
                          (g.x_f - s * (g.l_bc + g.x_f), g.y_f - s * g.y_f)))
        q_gain, (q_x, q_z) = self._gains['Q']
        followers.append((masses.upper_guide_mass, 0.5 * q_gain,
                          (0.5 * (g.x_l + q_x), 0.5 * (g.y_l + q_z))))
        self._followers = tuple(followers)
        #: sum m k, sum m k^2, sum m k offset (x, z), sum m offset_z
        self._follower_moment = math.fsum(m * k for m, k, _ in followers)
        self._follower_inertia = math.fsum(m * k * k for m, k, _ in followers)
        self._follower_offset = tuple(math.fsum(m * k * offset[axis] for m, k, offset in followers)
                                      for axis in (0, 1))
        self._follower_height = math.fsum(m * offset[1] for m, _, offset in followers)
        #: the rocker's and the upper guide's own inertias: both turn with theta of C-F
        self._turning_inertia = self._inertias['rocker'] + self._inertias['upper_guide']

    def _unit_coefficients(self, crank_angle: np.ndarray):
        """Return B's motion at unit speed and the arrays of sample_coefficients.

        At unit speed B's velocity is B' and its acceleration B''.
        """
        unit = self.linkage.solve(crank_angle, 1.0, 0.0)
        a, b = unit.hinge_a.position, unit.hinge_b
        return b, (a[:, 0], a[:, 1], b.position[:, 0] - a[:, 0], b.position[:, 1] - a[:, 1],
                   b.velocity[:, 0], b.velocity[:, 1], b.acceleration[:, 0],
                   b.acceleration[:, 1])

    def _body_accelerations(self, coefficients):
        """Yield each moving body's (mass, c'') with c'' as an (x, z) pair; the balance's input."""
        a_x, a_z, _, _, _, _, ddb_x, ddb_z = coefficients
        for mass, k, _ in self._followers:
            if mass > 0.0:
                yield mass, (k * ddb_x, k * ddb_z)
        if self.masses.connecting_rod_mass > 0.0:
            yield self.masses.connecting_rod_mass, (0.5 * (ddb_x - a_x), 0.5 * (ddb_z - a_z))

    def _terms(self, coefficients):
        """Return the speed-free sums the loads are made of, floats or arrays alike.

        ``(J, H, V, V', S1_x, S1_z, S2_x, S2_z, L1, L2)``: generalised inertia and half its
        derivative, potential energy and its derivative, the mass-weighted sums of c' and c''
        (force), and of c x c' + I theta' and c x c'' + I theta'' (moment about O).
        Arguments are :meth:`Linkage.sample_coefficients`' values.
        """
        a_x, a_z, u_x, u_z, db_x, db_z, ddb_x, ddb_z = coefficients
        g, m = self.linkage.geometry, self.masses
        b_x, b_z = a_x + u_x, a_z + u_z
        first, second = self._follower_moment, self._follower_inertia
        offset_x, offset_z = self._follower_offset
        # the crank turns with theta' = 1 and theta'' = 0, its centre of mass at O
        inertia = m.crank_inertia + second * (db_x * db_x + db_z * db_z)
        half_derivative = second * (db_x * ddb_x + db_z * ddb_z)
        potential = self._follower_height + first * b_z
        potential_rate = first * db_z
        s1_x, s1_z, s2_x, s2_z = first * db_x, first * db_z, first * ddb_x, first * ddb_z
        moment1 = (m.crank_inertia + _cross(offset_x, offset_z, db_x, db_z)
                   + second * _cross(b_x, b_z, db_x, db_z))
        moment2 = _cross(offset_x, offset_z, ddb_x, ddb_z) + second * _cross(b_x, b_z, ddb_x,
                                                                             ddb_z)
        if self._turning_inertia > 0.0:
            r_x, r_z = b_x - g.l_bc - g.x_f, b_z - g.y_f
            theta1 = _cross(r_x, r_z, db_x, db_z) / self._rocker_length_sq
            theta2 = _cross(r_x, r_z, ddb_x, ddb_z) / self._rocker_length_sq
            inertia = inertia + self._turning_inertia * theta1 * theta1
            half_derivative = half_derivative + self._turning_inertia * theta1 * theta2
            moment1 = moment1 + self._turning_inertia * theta1
            moment2 = moment2 + self._turning_inertia * theta2
        rod_mass = m.connecting_rod_mass
        if rod_mass > 0.0:
            # rod AB: centre at the midpoint; A' = (-A_z, A_x), A'' = -A
            c_x, c_z = 0.5 * (a_x + b_x), 0.5 * (a_z + b_z)
            c1_x, c1_z = 0.5 * (db_x - a_z), 0.5 * (db_z + a_x)
            c2_x, c2_z = 0.5 * (ddb_x - a_x), 0.5 * (ddb_z - a_z)
            inv_length_sq = 1.0 / (g.l_ab * g.l_ab)
            theta1 = _cross(u_x, u_z, db_x + a_z, db_z - a_x) * inv_length_sq
            theta2 = _cross(u_x, u_z, ddb_x + a_x, ddb_z + a_z) * inv_length_sq
            rod_inertia = self._inertias['connecting_rod']
            inertia = inertia + rod_mass * (c1_x * c1_x + c1_z * c1_z) \
                + rod_inertia * theta1 * theta1
            half_derivative = half_derivative + rod_mass * (c1_x * c2_x + c1_z * c2_z) \
                + rod_inertia * theta1 * theta2
            potential = potential + rod_mass * c_z
            potential_rate = potential_rate + rod_mass * c1_z
            s1_x, s1_z = s1_x + rod_mass * c1_x, s1_z + rod_mass * c1_z
            s2_x, s2_z = s2_x + rod_mass * c2_x, s2_z + rod_mass * c2_z
            moment1 = moment1 + rod_mass * _cross(c_x, c_z, c1_x, c1_z) + rod_inertia * theta1
            moment2 = moment2 + rod_mass * _cross(c_x, c_z, c2_x, c2_z) + rod_inertia * theta2
        return (inertia, half_derivative, STANDARD_GRAVITY * potential,
                STANDARD_GRAVITY * potential_rate, s1_x, s1_z, s2_x, s2_z, moment1, moment2)

    @staticmethod
    def _compose(terms, omega, epsilon):
        inertia, half_derivative, _, potential_rate, s1_x, s1_z, s2_x, s2_z, m1, m2 = terms
        omega_sq = omega * omega
        torque = inertia * epsilon + half_derivative * omega_sq + potential_rate
        return (torque, torque * omega,
                -(s1_x * epsilon + s2_x * omega_sq), -(s1_z * epsilon + s2_z * omega_sq),
                -(m1 * epsilon + m2 * omega_sq))

    def loads_sample(self, crank_angle: float, crank_speed: float,
                     crank_acceleration: float = 0.0) -> tuple[float, float, float, float, float]:
        """Return one sample's loads as plain floats (the input assumed finite).

        Crank torque [N m], drive power [W], shaking force x, z [N], shaking moment about O
        [N m].
        """
        return self.loads_from_coefficients(self.linkage.sample_coefficients(crank_angle),
                                            crank_speed, crank_acceleration)

    def loads_from_coefficients(
            self, coefficients: tuple[float, ...], crank_speed: float,
            crank_acceleration: float = 0.0) -> tuple[float, float, float, float, float]:
        """Return :meth:`loads_sample`'s floats from :meth:`Linkage.sample_coefficients`."""
        return self._compose(self._terms(coefficients), crank_speed, crank_acceleration)

    def loads(self, crank_angle, crank_speed, crank_acceleration=0.0) -> 'DriveLoads':
        """Return the loads for crank samples (scalars or 1-D arrays, broadcast together)."""
        motion = self.linkage.solve(crank_angle, crank_speed, crank_acceleration)  # checks input
        phi, omega, epsilon = motion.crank_angle, motion.crank_speed, motion.crank_acceleration
        _, coefficients = self._unit_coefficients(phi)
        terms = tuple(np.broadcast_to(t, phi.shape) for t in self._terms(coefficients))
        torque, power, force_x, force_z, moment = self._compose(terms, omega, epsilon)
        tray_forces = {tray: -mass * motion.tray(tray).acceleration
                       for tray, mass in zip(TRAYS, self.masses.tray_masses)}
        return DriveLoads(phi, omega, epsilon, torque, power, np.stack([force_x, force_z], 1),
                          moment, tray_forces, 0.5 * terms[0] * omega * omega, terms[2])


@dataclass(frozen=True)
class DriveLoads:
    """Per crank sample (arrays of length N): torque, power, frame loads and energies.

    ``crank_torque`` [N m] drives the crank forward (positive: the motor works);
    ``drive_power`` [W] is torque times speed; ``shaking_force`` (N, 2) [N] and
    ``shaking_moment`` [N m, positive from x towards z] are what the frame takes, dynamic part;
    ``tray_inertial_force`` maps each tray to its d'Alembert force ``-m a`` (N, 2) [N];
    ``kinetic_energy`` and ``potential_energy`` [J] are the moving parts' (potential from z = 0).
    """

    crank_angle: np.ndarray
    crank_speed: np.ndarray
    crank_acceleration: np.ndarray
    crank_torque: np.ndarray
    drive_power: np.ndarray
    shaking_force: np.ndarray
    shaking_moment: np.ndarray
    tray_inertial_force: dict
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray


@dataclass(frozen=True)
class DriveCycle:
    """The drive's figures over one steady crank cycle at ``frequency_hz``.

    Torques in N m, powers in W, forces in N. ``mean_power`` is zero up to round-off in this
    loss-free model (see the module doc). The balancing figures concern the first harmonic of
    the shaking force: ``counter_phase_mass_ratio`` is the moving mass that swings against the
    lower tray over the mass that swings with it, each weighted by how far it moves (1: balanced
    to first order); ``balancing_mass`` [kg] is what to add to the lower tray (negative: to
    remove) to cancel that harmonic, and ``residual_first_harmonic_force`` what would remain.
    """

    frequency_hz: float
    peak_torque: float
    rms_torque: float
    mean_power: float
    peak_power: float
    peak_shaking_force: tuple[float, float]
    first_harmonic_force: tuple[float, float]
    peak_shaking_moment: float
    counter_phase_mass_ratio: float
    balancing_mass: float
    residual_first_harmonic_force: float

    def as_dict(self) -> dict:
        """Return the figures as plain Python numbers; an undefined one (inf) as None.

        The counter-phase ratio is infinite when nothing swings with the lower tray (no lower
        tray mass); JSON has no infinity, and a report must stay readable by strict parsers.
        """
        return {key: None if isinstance(value, float) and not math.isfinite(value) else value
                for key, value in self.__dict__.items()}


def _pair(values: np.ndarray) -> tuple[float, float]:
    """Return the (x, z) components of a planar vector as floats."""
    return float(values[0]), float(values[1])


def _first_harmonic(crank_angle: np.ndarray, values: np.ndarray) -> np.ndarray:
    # complex amplitude of exp(i phi) in values (samples uniform over one turn), per column
    return 2.0 * (np.exp(-1j * crank_angle) @ values) / crank_angle.shape[0]


def drive_cycle(model: DriveModel, frequency_hz: float,
                samples_per_cycle: int = 3600) -> DriveCycle:
    """Return the drive's figures over one cycle at a constant crank frequency."""
    if not (math.isfinite(frequency_hz) and frequency_hz > 0.0):
        raise ValueError(f'frequency_hz must be a positive number, got {frequency_hz!r}')
    crank_angle = np.linspace(0.0, 2.0 * math.pi, samples_per_cycle, endpoint=False)
    omega = 2.0 * math.pi * frequency_hz
    loads = model.loads(crank_angle, omega)
    balance = _balance(model, crank_angle)
    harmonic = np.abs(_first_harmonic(crank_angle, loads.shaking_force))
    return DriveCycle(
        frequency_hz=frequency_hz,
        peak_torque=float(np.max(np.abs(loads.crank_torque))),
        rms_torque=float(np.sqrt(np.mean(loads.crank_torque ** 2))),
        mean_power=float(np.mean(loads.drive_power)),
        peak_power=float(np.max(np.abs(loads.drive_power))),
        peak_shaking_force=_pair(np.max(np.abs(loads.shaking_force), axis=0)),
        first_harmonic_force=_pair(harmonic),
        peak_shaking_moment=float(np.max(np.abs(loads.shaking_moment))),
        counter_phase_mass_ratio=balance[0],
        balancing_mass=balance[1],
        residual_first_harmonic_force=balance[2] * omega * omega)


def _balance(model: DriveModel, crank_angle: np.ndarray) -> tuple[float, float, float]:
    """Return the counter-phase mass ratio, the balancing mass and the residual per omega**2.

    Each body's first harmonic of c'' is projected on the lower tray's (B''): the projection,
    times its mass, is the mass it is worth at the lower tray -- negative when it swings against.
    """
    b, coefficients = model._unit_coefficients(crank_angle)
    reference = _first_harmonic(crank_angle, b.acceleration)
    norm = float(np.real(np.vdot(reference, reference)))
    with_lower = against_lower = 0.0
    total = np.zeros(2, dtype=complex)
    for mass, c2 in model._body_accelerations(coefficients):
        harmonic = _first_harmonic(crank_angle, np.stack(np.broadcast_arrays(*c2), axis=1))
        total += mass * harmonic
        worth = mass * float(np.real(np.vdot(reference, harmonic))) / norm
        if worth > 0.0:
            with_lower += worth
        else:
            against_lower -= worth
    balancing_mass = -float(np.real(np.vdot(reference, total))) / norm
    residual = float(np.linalg.norm(total + balancing_mass * reference))
    ratio = against_lower / with_lower if with_lower > 0.0 else math.inf
    return ratio, balancing_mass, residual
