# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The pure model of the conveyor: numpy only, no rclpy, no files.

Start with :class:`Linkage`: ``Linkage(Geometry.paper()).solve(crank_angle, crank_speed)``.
"""

from shaker_twin.model.errors import CrankInputError, GeometryError, ModelError
from shaker_twin.model.mechanism.figures import (cycle_figures, STANDARD_GRAVITY, tray_figures,
                                                 TrayFigures)
from shaker_twin.model.mechanism.geometry import (AssemblyReport, BRANCHES, check_assembly,
                                                  Geometry, GEOMETRY_PARAMETERS, TRAY_PARAMETERS)
from shaker_twin.model.mechanism.kinematics import (HINGES, Linkage, LinkageMotion, PointMotion,
                                                    TRAY_HINGES, TRAYS)
from shaker_twin.model.schema import ParameterSpec

__all__ = [
    'AssemblyReport', 'BRANCHES', 'check_assembly', 'CrankInputError', 'cycle_figures',
    'Geometry', 'GEOMETRY_PARAMETERS', 'GeometryError', 'HINGES', 'Linkage', 'LinkageMotion',
    'ModelError', 'ParameterSpec', 'PointMotion', 'STANDARD_GRAVITY', 'TRAY_HINGES',
    'TRAY_PARAMETERS', 'tray_figures', 'TrayFigures', 'TRAYS',
]
