# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Hypothesis strategies shared by the model tests: random geometries that do assemble."""

import math

from hypothesis import assume
from hypothesis import strategies as st

from shaker_twin.model.mechanism.geometry import BRANCHES, Geometry


@st.composite
def feasible_geometries(draw):
    """Draw a geometry that assembles over a full turn, with B1 = F + (l_bc, 0) as eq. 6 needs.

    l_ab is drawn inside the interval where the crank loop closes, at least 5 % of that
    interval away from either toggle position.
    """
    l_oa = draw(st.floats(0.0005, 0.02))
    l_cf = draw(st.floats(max(0.02, 2.5 * l_oa), 0.2))
    x_f = draw(st.floats(0.05, 0.5))
    y_f = draw(st.floats(-0.3, 0.5))
    l_bc = draw(st.floats(0.0, 0.1))
    x_b1, y_b1 = x_f + l_bc, y_f
    distance = math.hypot(x_b1, y_b1)
    assume(distance > l_oa + 0.01)
    shortest_l_ab = max(distance + l_oa - l_cf, l_cf - distance + l_oa)
    longest_l_ab = distance - l_oa + l_cf
    position = draw(st.floats(0.05, 0.95))
    return Geometry(
        l_oa=l_oa, l_ab=shortest_l_ab + position * (longest_l_ab - shortest_l_ab),
        l_bc=l_bc, l_cf=l_cf, l_bb1=l_cf, l_kf=draw(st.floats(0.01, 0.3)),
        l_lq=draw(st.floats(0.01, 0.6)), x_b1=x_b1, y_b1=y_b1, x_f=x_f, y_f=y_f,
        x_l=draw(st.floats(-0.3, 0.5)), y_l=draw(st.floats(-0.3, 0.5)),
        branch=draw(st.sampled_from(BRANCHES)))
