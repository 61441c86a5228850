# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The conveyor's geometry: parameter schema, validation and the assembly check.

The names are the paper's symbols (Korendiy et al. 2025, eqs. 1-7) in lower case, prefixed with
``geometry.`` as the node parameters are; all lengths and coordinates are in metres in the
paper's plane (x along the conveyor, y up), which is the contract's ``machine_frame`` x-z plane.

Eqs. (6)-(7) put C at ``B - (l_bc, 0)`` and K, Q on the rocker through F, which is only a rigid
mechanism when C stays on the circle of radius ``l_cf`` about F, i.e. when the virtual pivot B1
of the paper is ``F + (l_bc, 0)`` and ``l_bb1 == l_cf``. :func:`check_assembly` enforces that
together with the closure of the crank loop O-A-B-B1 over a whole turn.
"""

from dataclasses import dataclass, fields
import math
from typing import Any, Mapping

from shaker_twin.model.errors import GeometryError
from shaker_twin.model.schema import ParameterSpec

#: Which of the two intersections of eq. (4) is B. ``lower``: B lies clockwise of the directed
#: line from A to B1 (below it in the paper's layout; this reproduces the paper's figures).
#: ``upper``: counter-clockwise of it.
BRANCHES = ('lower', 'upper')

#: The trays in the contract's order, and the hinge that represents each (paper's trays 3-5).
TRAYS = ('lower', 'intermediate', 'upper')
TRAY_HINGES = {'lower': 'B', 'intermediate': 'K', 'upper': 'Q'}

#: Tolerance on the rigidity of the lower tray's guide (|CF| against l_cf), in metres. Far below
#: any manufacturing tolerance, far above the round-off of converting millimetres to metres.
GUIDE_TOLERANCE_M = 1e-9


#: The one schema of the geometry: node declarations, the YAML and the docs' tables come from it.
GEOMETRY_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('geometry.l_oa', 0.002, 'm', 'crank OA length (eq. 1)'),
    ParameterSpec('geometry.l_ab', 0.2612, 'm', 'connecting rod AB length'),
    ParameterSpec('geometry.l_bc', 0.0, 'm',
                  'horizontal offset of hinge C behind hinge B on the lower tray (0: coincident)'),
    ParameterSpec('geometry.l_cf', 0.0728, 'm', 'rocker arm CF length (pivot F to hinge C)'),
    ParameterSpec('geometry.l_bb1', 0.0728, 'm',
                  'radius of the path of B about the virtual pivot B1 (equals l_cf)'),
    ParameterSpec('geometry.l_kf', 0.0904, 'm', 'rocker arm KF length (pivot F to hinge K)'),
    ParameterSpec('geometry.l_lq', 0.285, 'm', 'upper guide LQ length (pivot L to hinge Q)'),
    ParameterSpec('geometry.x_b1', 0.2132, 'm', 'x of the virtual pivot B1 (equals x_f + l_bc)'),
    ParameterSpec('geometry.y_b1', 0.1627, 'm', 'y (up) of the virtual pivot B1 (equals y_f)'),
    ParameterSpec('geometry.x_f', 0.2132, 'm', 'x of the fixed rocker pivot F'),
    ParameterSpec('geometry.y_f', 0.1627, 'm', 'y (up) of the fixed rocker pivot F'),
    ParameterSpec('geometry.x_l', 0.1382, 'm', 'x of the fixed upper-guide pivot L'),
    ParameterSpec('geometry.y_l', 0.1627, 'm', 'y (up) of the fixed upper-guide pivot L'),
    ParameterSpec('geometry.branch', 'lower', '',
                  "solution of eq. (4) for B: lower (the paper's) or upper"),
)

#: Per tray, the deck's inclination: the attitude in each tray's pose, and the plane the
#: throw number is measured against. The trays translate (parallel guides), so it is constant.
TRAY_PARAMETERS: tuple[ParameterSpec, ...] = tuple(
    ParameterSpec(f'trays.{tray}.deck_angle', 0.0, 'rad',
                  f'inclination of the {tray} tray deck, rising along +x (0: horizontal)',
                  minimum=-0.5, maximum=0.5)
    for tray in TRAYS)

_LENGTHS = ('l_oa', 'l_ab', 'l_cf', 'l_bb1', 'l_kf', 'l_lq')


@dataclass(frozen=True)
class Geometry:
    """The linkage's dimensions in metres (paper's symbols, lower case); see the module doc."""

    l_oa: float
    l_ab: float
    l_bc: float
    l_cf: float
    l_bb1: float
    l_kf: float
    l_lq: float
    x_b1: float
    y_b1: float
    x_f: float
    y_f: float
    x_l: float
    y_l: float
    branch: str = 'lower'

    @classmethod
    def paper(cls) -> 'Geometry':
        """Return the geometry of the paper's section 3 (its default operating geometry)."""
        return cls.from_parameters({})

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> 'Geometry':
        """Build a geometry from contract-named parameters; absent ones take the paper's values.

        ``parameters`` maps ``geometry.<name>`` (or the bare ``<name>``) to a value. Unknown
        ``geometry.*`` keys and values of the wrong type raise :class:`GeometryError` naming the
        key. The result is not yet checked for assembly: see :func:`check_assembly`.
        """
        known = {spec.name: spec for spec in GEOMETRY_PARAMETERS}
        values = {}
        for key, value in parameters.items():
            name = key if key.startswith('geometry.') else f'geometry.{key}'
            if name not in known:
                if key.startswith('geometry.') or key in {f.name for f in fields(cls)}:
                    raise GeometryError(f'unknown geometry parameter {key!r}; known: '
                                        + ', '.join(known), (name,))
                continue
            values[name] = value
        kwargs = {}
        for spec in GEOMETRY_PARAMETERS:
            value = values.get(spec.name, spec.default)
            field_name = spec.name.split('.', 1)[1]
            if field_name == 'branch':
                if value not in BRANCHES:
                    raise GeometryError(
                        f'{spec.name} must be one of {", ".join(BRANCHES)}, got {value!r}',
                        (spec.name,))
            else:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise GeometryError(
                        f'{spec.name} must be a number in metres, got {value!r}', (spec.name,))
                value = float(value)
                if not math.isfinite(value):
                    raise GeometryError(f'{spec.name} must be finite, got {value!r}',
                                        (spec.name,))
            kwargs[field_name] = value
        return cls(**kwargs)

    def as_parameters(self) -> dict[str, Any]:
        """Return the geometry as contract-named parameters (``geometry.l_oa``: value, ...)."""
        return {f'geometry.{f.name}': getattr(self, f.name) for f in fields(self)}

    @property
    def branch_sign(self) -> float:
        """Return -1.0 for the lower branch, +1.0 for the upper, as used by the solver."""
        return -1.0 if self.branch == 'lower' else 1.0


@dataclass(frozen=True)
class AssemblyReport:
    """The margins by which the linkage assembles over a full crank turn, in metres.

    ``stretch_margin``: how much shorter |A B1| stays than l_ab + l_bb1 at its longest;
    ``fold_margin``: how much longer |A B1| stays than |l_ab - l_bb1| at its shortest;
    ``guide_error``: the largest deviation of |C F| from l_cf on the circle C runs on.
    """

    stretch_margin: float
    fold_margin: float
    guide_error: float

    @property
    def transmission_margin(self) -> float:
        """Return the smaller of the stretch and fold margins (distance to a toggle position)."""
        return min(self.stretch_margin, self.fold_margin)


def _mm(value: float) -> str:
    return f'{value * 1e3:.6g} mm'


def check_assembly(geometry: Geometry) -> AssemblyReport:
    """Check that ``geometry`` assembles over a full crank turn on its branch.

    Raises :class:`GeometryError` naming the parameters at fault and saying by how much the
    loop fails to close. Returns the margins when it does assemble.
    """
    for name in _LENGTHS:
        if getattr(geometry, name) <= 0.0:
            raise GeometryError(f'geometry.{name} must be a positive length, got '
                                f'{getattr(geometry, name)!r} m', (f'geometry.{name}',))
    if geometry.l_bc < 0.0:
        raise GeometryError(f'geometry.l_bc must be zero or positive, got {geometry.l_bc!r} m',
                            ('geometry.l_bc',))

    # |A B1| over a turn spans exactly [| |O B1| - l_oa |, |O B1| + l_oa] since A circles O.
    loop = ('geometry.l_oa', 'geometry.l_ab', 'geometry.l_bb1', 'geometry.x_b1',
            'geometry.y_b1')
    pivot_distance = math.hypot(geometry.x_b1, geometry.y_b1)
    longest = pivot_distance + geometry.l_oa
    shortest = abs(pivot_distance - geometry.l_oa)
    stretch_margin = geometry.l_ab + geometry.l_bb1 - longest
    fold_margin = shortest - abs(geometry.l_ab - geometry.l_bb1)
    if stretch_margin <= 0.0:
        angle = math.degrees(math.atan2(-geometry.y_b1, -geometry.x_b1)) % 360.0
        raise GeometryError(
            f'the crank loop O-A-B-B1 cannot close over a full turn: at crank angle '
            f'{angle:.1f} deg |A B1| = {_mm(longest)} exceeds l_ab + l_bb1 = '
            f'{_mm(geometry.l_ab + geometry.l_bb1)} by {_mm(-stretch_margin)}; change '
            + ', '.join(loop), loop)
    if fold_margin <= 0.0:
        angle = math.degrees(math.atan2(geometry.y_b1, geometry.x_b1)) % 360.0
        raise GeometryError(
            f'the crank loop O-A-B-B1 cannot close over a full turn: at crank angle '
            f'{angle:.1f} deg |A B1| = {_mm(shortest)} is shorter than |l_ab - l_bb1| = '
            f'{_mm(abs(geometry.l_ab - geometry.l_bb1))} by {_mm(-fold_margin)}; change '
            + ', '.join(loop), loop)

    # The lower tray translates, so C = B - (l_bc, 0) runs on B's circle shifted by -l_bc. For a
    # rigid guide that circle must be the one of radius l_cf about F; the largest departure of
    # |C F| from l_cf on it is the centres' distance plus the radii's difference.
    guide_error = (math.hypot(geometry.x_b1 - geometry.l_bc - geometry.x_f,
                              geometry.y_b1 - geometry.y_f)
                   + abs(geometry.l_bb1 - geometry.l_cf))
    if guide_error > GUIDE_TOLERANCE_M:
        guide = ('geometry.x_b1', 'geometry.y_b1', 'geometry.l_bb1', 'geometry.x_f',
                 'geometry.y_f', 'geometry.l_bc', 'geometry.l_cf')
        raise GeometryError(
            f'the lower tray guide cannot stay rigid: |C F| departs from l_cf = '
            f'{_mm(geometry.l_cf)} by up to {_mm(guide_error)} on the path of C; eqs. (6)-(7) '
            f'need '
            f'x_b1 = x_f + l_bc ({_mm(geometry.x_b1)} vs {_mm(geometry.x_f + geometry.l_bc)}), '
            f'y_b1 = y_f ({_mm(geometry.y_b1)} vs {_mm(geometry.y_f)}) and l_bb1 = l_cf '
            f'({_mm(geometry.l_bb1)} vs {_mm(geometry.l_cf)}); change ' + ', '.join(guide),
            guide)
    return AssemblyReport(stretch_margin, fold_margin, guide_error)
