# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Exact, vectorised kinematics of the three-tray conveyor (paper eqs. 1-7 and derivatives).

Positions follow the paper: A on the crank circle (eq. 1), B at the intersection of the circle
of radius l_ab about A with the circle of radius l_bb1 about B1 (eqs. 2-4, on the chosen
branch), and K, Q on the rocker through F (eqs. 6-7), which are affine in B.

Derivatives are analytic. With the geometric velocity coefficient B' = dB/dphi and B'' =
d2B/dphi2 obtained by differentiating the two loop-closure equations

    (B - A) . (B - A) = l_ab**2,        (B - B1) . (B - B1) = l_bb1**2

once and twice with respect to the crank angle phi, the hinge velocity is ``omega * B'`` and its
acceleration ``epsilon * B' + omega**2 * B''`` for a crank of any speed law. K and Q inherit
``-l_kf / l_cf`` and ``-l_lq / l_cf`` times B's derivatives.

Points are returned in the contract's frame: column 0 is x (along the conveyor), column 1 is z
(up, the paper's y), in metres.
"""

from dataclasses import dataclass
from functools import cached_property
import math

import numpy as np

from shaker_twin.model.errors import CrankInputError
from shaker_twin.model.mechanism.geometry import (AssemblyReport, check_assembly, Geometry,
                                                  TRAY_HINGES, TRAYS)

#: Every hinge the model computes: crank pin A, hinges B and C of the lower tray, K, Q.
HINGES = ('A', 'B', 'C', 'K', 'Q')

# Samples per block: the working set (a few dozen arrays of this length) stays in a 2 MiB L2
# cache, which makes numpy's element-wise passes several times faster than on whole arrays.
_BLOCK = 8192


@dataclass(frozen=True)
class PointMotion:
    """Position [m], velocity [m/s] and acceleration [m/s^2] of one hinge, each shape (N, 2).

    Column 0 is x (along the conveyor), column 1 is z (up).
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class LinkageMotion:
    """The conveyor's state for N crank samples, as computed by :meth:`Linkage.solve`."""

    def __init__(self, linkage: 'Linkage', crank_angle: np.ndarray, crank_speed: np.ndarray,
                 crank_acceleration: np.ndarray, states: np.ndarray):
        self.linkage = linkage
        self.crank_angle = crank_angle
        self.crank_speed = crank_speed
        self.crank_acceleration = crank_acceleration
        # states[hinge (B, K, Q), quantity (position, velocity, acceleration), axis, sample]
        self._states = states

    def __len__(self) -> int:
        """Return the number of crank samples."""
        return self.crank_angle.shape[0]

    def _solved(self, index: int) -> PointMotion:
        hinge = self._states[index]
        return PointMotion(hinge[0].T, hinge[1].T, hinge[2].T)

    @cached_property
    def hinge_b(self) -> PointMotion:
        """Hinge B of the lower tray."""
        return self._solved(0)

    @cached_property
    def hinge_k(self) -> PointMotion:
        """Hinge K of the intermediate tray."""
        return self._solved(1)

    @cached_property
    def hinge_q(self) -> PointMotion:
        """Hinge Q of the upper tray."""
        return self._solved(2)

    @cached_property
    def hinge_a(self) -> PointMotion:
        """The crank pin A (eq. 1), with its exact velocity and acceleration."""
        radius = self.linkage.geometry.l_oa
        cos, sin = np.cos(self.crank_angle), np.sin(self.crank_angle)
        omega, epsilon = self.crank_speed, self.crank_acceleration
        position = radius * np.stack([cos, sin], axis=1)
        velocity = (radius * omega)[:, None] * np.stack([-sin, cos], axis=1)
        acceleration = (radius * epsilon)[:, None] * np.stack([-sin, cos], axis=1) \
            - (omega * omega)[:, None] * position
        return PointMotion(position, velocity, acceleration)

    @cached_property
    def hinge_c(self) -> PointMotion:
        """Hinge C of the lower tray, ``l_bc`` behind B; the tray translates, so C moves as B."""
        b = self.hinge_b
        return PointMotion(b.position - np.array([self.linkage.geometry.l_bc, 0.0]),
                           b.velocity, b.acceleration)

    def hinge(self, name: str) -> PointMotion:
        """Return the motion of hinge ``name`` (one of :data:`HINGES`)."""
        if name not in HINGES:
            raise KeyError(f'unknown hinge {name!r}; hinges are {", ".join(HINGES)}')
        return getattr(self, f'hinge_{name.lower()}')

    def tray(self, name: str) -> PointMotion:
        """Return the motion of the hinge representing tray ``name`` (one of :data:`TRAYS`)."""
        if name not in TRAY_HINGES:
            raise KeyError(f'unknown tray {name!r}; trays are {", ".join(TRAYS)}')
        return self.hinge(TRAY_HINGES[name])


def _as_samples(name: str, value) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim > 1:
        raise CrankInputError(f'{name} must be a scalar or a 1-D array, got shape {array.shape}')
    return array


class Linkage:
    """The conveyor's mechanism for one geometry: checked once, then solved for any samples.

    Raises :class:`~shaker_twin.model.errors.GeometryError` (naming the parameters at fault)
    when the geometry cannot assemble over a full crank turn.
    """

    def __init__(self, geometry: Geometry):
        self.geometry = geometry
        self.assembly: AssemblyReport = check_assembly(geometry)
        g = geometry
        self._sign = g.branch_sign
        self._l_ab_sq = g.l_ab * g.l_ab
        self._half_k = 0.5 * (g.l_ab * g.l_ab - g.l_bb1 * g.l_bb1)
        kappa = g.l_kf / g.l_cf
        mu = g.l_lq / g.l_cf
        # K = F + kappa (F - C) and Q = L + mu (F - C) with C = B - (l_bc, 0): affine in B.
        self._affine_gain = np.array([-kappa, -mu])
        self._affine_offset = np.array([
            [g.x_f + kappa * (g.x_f + g.l_bc), g.y_f + kappa * g.y_f],
            [g.x_l + mu * (g.x_f + g.l_bc), g.y_l + mu * g.y_f],
        ])
        self._scalar_affine = (tuple(self._affine_gain.tolist()),
                               tuple(tuple(row) for row in self._affine_offset.tolist()))

    def solve(self, crank_angle, crank_speed, crank_acceleration=0.0) -> LinkageMotion:
        """Compute positions, velocities and accelerations of every hinge.

        Arguments (scalars or 1-D arrays, broadcast together): ``crank_angle`` phi [rad],
        ``crank_speed`` omega [rad/s], ``crank_acceleration`` epsilon [rad/s^2]. Raises
        :class:`~shaker_twin.model.errors.CrankInputError` for non-finite or ill-shaped input.
        """
        samples = {'crank_angle': _as_samples('crank_angle', crank_angle),
                   'crank_speed': _as_samples('crank_speed', crank_speed),
                   'crank_acceleration': _as_samples('crank_acceleration', crank_acceleration)}
        try:
            phi, omega, epsilon = np.broadcast_arrays(*samples.values())
        except ValueError:
            shapes = ', '.join(f'{k} {v.shape}' for k, v in samples.items())
            raise CrankInputError(f'crank samples of different lengths: {shapes}') from None
        phi, omega, epsilon = (np.atleast_1d(a) for a in (phi, omega, epsilon))
        for name, array in zip(samples, (phi, omega, epsilon)):
            if not np.isfinite(array).all():
                bad = int(np.flatnonzero(~np.isfinite(array))[0])
                raise CrankInputError(f'{name} is not finite at sample {bad}: {array[bad]!r}')
        count = phi.shape[0]
        states = np.empty((3, 3, 2, count))
        for start in range(0, count, _BLOCK):
            stop = min(start + _BLOCK, count)
            self._solve_block(phi[start:stop], omega[start:stop], epsilon[start:stop],
                              states[:, :, :, start:stop])
        return LinkageMotion(self, phi, omega, epsilon, states)

    def sample_coefficients(self, crank_angle: float) -> tuple[float, ...]:
        """Return the crank pin A and hinge B with B's geometric derivatives at one angle.

        Plain floats: A_x, A_z (A' is (-A_z, A_x) and A'' is -A), u = B - A (x, z), B' =
        dB/dphi (x, z) and B'' = d2B/dphi2 (x, z) -- the speed-free part of the motion, from
        which :meth:`solve_sample` and the drive dynamics compose theirs.
        """
        g = self.geometry
        a_x, a_z = g.l_oa * math.cos(crank_angle), g.l_oa * math.sin(crank_angle)
        d_x, d_z = g.x_b1 - a_x, g.y_b1 - a_z
        inv_dist_sq = 1.0 / (d_x * d_x + d_z * d_z)
        p = self._half_k * inv_dist_sq + 0.5
        q = self._sign * math.sqrt(self._l_ab_sq * inv_dist_sq - p * p)
        u_x, u_z = p * d_x - q * d_z, p * d_z + q * d_x
        w_x, w_z = u_x - d_x, u_z - d_z
        inv_det = 1.0 / (u_x * w_z - u_z * w_x)
        lam = (u_z * a_x - u_x * a_z) * inv_det
        db_x, db_z = lam * w_z, -lam * w_x
        rel_x, rel_z = db_x + a_z, db_z - a_x
        rhs_u = -(u_x * a_x + u_z * a_z + rel_x * rel_x + rel_z * rel_z)
        rhs_w = -(db_x * db_x + db_z * db_z)
        ddb_x = (rhs_u * w_z - u_z * rhs_w) * inv_det
        ddb_z = (u_x * rhs_w - rhs_u * w_x) * inv_det
        return a_x, a_z, u_x, u_z, db_x, db_z, ddb_x, ddb_z

    def solve_sample(self, crank_angle: float, crank_speed: float,
                     crank_acceleration: float = 0.0) -> tuple[float, ...]:
        """Solve one sample with plain floats: the live nodes' path, 20x faster than numpy.

        Returns 18 floats: for B, K, Q in turn, position x, z [m], velocity x, z [m/s],
        acceleration x, z [m/s^2] -- the same formulas as :meth:`solve` (tested equal). The
        input is assumed finite (the caller has checked it).
        """
        return self.motion_from_coefficients(self.sample_coefficients(crank_angle),
                                             crank_speed, crank_acceleration)

    def motion_from_coefficients(self, coefficients: tuple[float, ...], crank_speed: float,
                                 crank_acceleration: float = 0.0) -> tuple[float, ...]:
        """Return :meth:`solve_sample`'s 18 floats from :meth:`sample_coefficients`' values.

        For a caller that needs the coefficients too (the live drive loads), without solving
        the linkage twice.
        """
        a_x, a_z, u_x, u_z, db_x, db_z, ddb_x, ddb_z = coefficients
        omega, epsilon = crank_speed, crank_acceleration
        omega_sq = omega * omega
        x, z, v_x, v_z = a_x + u_x, a_z + u_z, db_x * omega, db_z * omega
        acc_x, acc_z = ddb_x * omega_sq + db_x * epsilon, ddb_z * omega_sq + db_z * epsilon
        (k_gain, q_gain), ((k_x, k_z), (q_x, q_z)) = self._scalar_affine
        # written out, not looped: this is the live nodes' per-sample path
        return (x, z, v_x, v_z, acc_x, acc_z,
                k_x + k_gain * x, k_z + k_gain * z, k_gain * v_x, k_gain * v_z,
                k_gain * acc_x, k_gain * acc_z,
                q_x + q_gain * x, q_z + q_gain * z, q_gain * v_x, q_gain * v_z,
                q_gain * acc_x, q_gain * acc_z)

    @property
    def hinge_gains(self) -> dict[str, tuple[float, tuple[float, float]]]:
        """Per tray hinge, the gain and offset that make it affine in B (eqs. 6-7).

        ``hinge = offset + gain * B``: B itself has gain 1 and offset 0; K and Q move against B,
        scaled by ``l_kf / l_cf`` and ``l_lq / l_cf``.
        """
        (k_gain, q_gain), (k_offset, q_offset) = self._scalar_affine
        return {'B': (1.0, (0.0, 0.0)), 'K': (k_gain, k_offset), 'Q': (q_gain, q_offset)}

    def _solve_block(self, phi, omega, epsilon, out):
        g = self.geometry
        a_x = np.cos(phi)
        a_x *= g.l_oa
        a_z = np.sin(phi)
        a_z *= g.l_oa
        # d = B1 - A; B = A + p d + q perp(d) with perp(d) = (-d_z, d_x) (eqs. 2-4).
        d_x = g.x_b1 - a_x
        d_z = g.y_b1 - a_z
        inv_dist_sq = d_x * d_x
        inv_dist_sq += d_z * d_z
        np.reciprocal(inv_dist_sq, out=inv_dist_sq)
        p = self._half_k * inv_dist_sq
        p += 0.5
        q = self._l_ab_sq * inv_dist_sq
        q -= p * p
        np.sqrt(q, out=q)
        q *= self._sign
        # u = B - A, w = B - B1 = u - d.
        u_x = p * d_x
        u_x -= q * d_z
        u_z = p * d_z
        u_z += q * d_x
        w_x = u_x - d_x
        w_z = u_z - d_z
        inv_det = u_x * w_z
        inv_det -= u_z * w_x
        np.reciprocal(inv_det, out=inv_det)

        position, velocity, acceleration = out[0, 0], out[0, 1], out[0, 2]
        np.add(a_x, u_x, out=position[0])
        np.add(a_z, u_z, out=position[1])

        # First derivative: u . (B' - A') = 0 and w . B' = 0, with A' = (-a_z, a_x), give
        # B' = lam (w_z, -w_x), lam = (u . A') / det.
        lam = u_z * a_x
        lam -= u_x * a_z
        lam *= inv_det
        db_x = lam * w_z
        db_z = lam * w_x
        db_z *= -1.0
        # Second derivative: u . B'' = u . A'' - |B' - A'|^2 with A'' = -A, and
        # w . B'' = -|B'|^2; solved by Cramer's rule with the same determinant.
        rel_x = db_x + a_z
        rel_z = db_z - a_x
        rhs_u = u_x * a_x
        rhs_u += u_z * a_z
        rhs_u += rel_x * rel_x
        rhs_u += rel_z * rel_z
        rhs_u *= -1.0
        rhs_w = db_x * db_x
        rhs_w += db_z * db_z
        rhs_w *= -1.0
        ddb_x = rhs_u * w_z
        ddb_x -= u_z * rhs_w
        ddb_x *= inv_det
        ddb_z = u_x * rhs_w
        ddb_z -= rhs_u * w_x
        ddb_z *= inv_det

        omega_sq = omega * omega
        np.multiply(db_x, omega, out=velocity[0])
        np.multiply(db_z, omega, out=velocity[1])
        np.multiply(ddb_x, omega_sq, out=acceleration[0])
        np.multiply(ddb_z, omega_sq, out=acceleration[1])
        db_x *= epsilon
        db_z *= epsilon
        acceleration[0] += db_x
        acceleration[1] += db_z

        # K and Q are affine in B (eqs. 6-7); their derivatives are B's scaled.
        for index in (0, 1):
            np.multiply(out[0], self._affine_gain[index], out=out[index + 1])
            out[index + 1, 0] += self._affine_offset[index][:, None]
