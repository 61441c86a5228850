# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The geometry schema, parameter checking and the assembly check."""

import math

import pytest

from shaker_twin.model.mechanism.geometry import (check_assembly, Geometry, GEOMETRY_PARAMETERS,
                                                  GeometryError)
from shaker_twin.model.mechanism.kinematics import Linkage

PAPER_MM = {'l_oa': 2, 'l_ab': 261.2, 'l_bc': 0, 'l_cf': 72.8, 'l_bb1': 72.8, 'l_kf': 90.4,
            'l_lq': 285, 'x_b1': 213.2, 'y_b1': 162.7, 'x_f': 213.2, 'y_f': 162.7,
            'x_l': 138.2, 'y_l': 162.7}


def test_defaults_are_the_papers_geometry_in_metres():
    geometry = Geometry.paper()
    for name, millimetres in PAPER_MM.items():
        assert getattr(geometry, name) == pytest.approx(millimetres / 1000.0, abs=1e-15)
    assert geometry.branch == 'lower'
    assert [spec.name for spec in GEOMETRY_PARAMETERS] == [
        f'geometry.{name}' for name in [*PAPER_MM, 'branch']]


def test_paper_geometry_assembles_with_margins():
    report = check_assembly(Geometry.paper())
    # |O B1| = 268.2 mm; crank 2 mm; l_ab + l_bb1 = 334 mm; l_ab - l_bb1 = 188.4 mm.
    distance = math.hypot(0.2132, 0.1627)
    assert report.stretch_margin == pytest.approx(0.334 - distance - 0.002)
    assert report.fold_margin == pytest.approx(distance - 0.002 - 0.1884)
    assert report.guide_error == 0.0


def test_parameters_accept_contract_and_bare_names():
    geometry = Geometry.from_parameters({'geometry.l_oa': 0.003, 'l_ab': 0.26,
                                         'frame_id': 'ignored: not geometry'})
    assert (geometry.l_oa, geometry.l_ab) == (0.003, 0.26)
    assert Geometry.from_parameters(geometry.as_parameters()) == geometry


@pytest.mark.parametrize('parameters, named, says', [
    ({'geometry.l_ob': 0.002}, 'geometry.l_ob', 'unknown geometry parameter'),
    ({'geometry.l_ab': '261.2'}, 'geometry.l_ab', 'must be a number in metres'),
    ({'geometry.l_ab': True}, 'geometry.l_ab', 'must be a number in metres'),
    ({'geometry.x_f': math.nan}, 'geometry.x_f', 'must be finite'),
    ({'geometry.branch': 'middle'}, 'geometry.branch', 'must be one of lower, upper'),
])
def test_malformed_parameters_are_named(parameters, named, says):
    with pytest.raises(GeometryError, match=says) as caught:
        Geometry.from_parameters(parameters)
    assert caught.value.parameters == (named,)
    assert named in str(caught.value)


def test_too_short_rod_fails_to_close_by_the_right_amount():
    # |A B1| reaches |O B1| + l_oa; make l_ab + l_bb1 exactly 1 mm short of that.
    longest = math.hypot(0.2132, 0.1627) + 0.002
    geometry = Geometry.from_parameters({'geometry.l_ab': longest - 0.0728 - 0.001})
    with pytest.raises(GeometryError) as caught:
        Linkage(geometry)
    message = str(caught.value)
    assert 'by 1 mm' in message
    assert 'cannot close over a full turn' in message
    assert {'geometry.l_ab', 'geometry.l_oa', 'geometry.l_bb1'} <= set(caught.value.parameters)
    # the crank points away from B1 there: 180 deg + atan2(162.7, 213.2)
    assert f'{180 + math.degrees(math.atan2(0.1627, 0.2132)):.1f} deg' in message


def test_folding_geometry_is_refused():
    # |l_ab - l_bb1| larger than the shortest |A B1|: B cannot reach the short side.
    shortest = math.hypot(0.2132, 0.1627) - 0.002
    geometry = Geometry.from_parameters({'geometry.l_ab': shortest + 0.0728 + 0.0005})
    with pytest.raises(GeometryError, match=r'shorter than \|l_ab - l_bb1\|.* by 0\.5 mm') as c:
        Linkage(geometry)
    assert 'geometry.l_ab' in c.value.parameters


@pytest.mark.parametrize('name', ['l_oa', 'l_ab', 'l_cf', 'l_bb1', 'l_kf', 'l_lq'])
def test_non_positive_lengths_are_refused(name):
    with pytest.raises(GeometryError, match=f'geometry.{name} must be a positive length') as c:
        Linkage(Geometry.from_parameters({f'geometry.{name}': 0.0}))
    assert c.value.parameters == (f'geometry.{name}',)


def test_negative_offset_is_refused():
    with pytest.raises(GeometryError, match='geometry.l_bc must be zero or positive'):
        Linkage(Geometry.from_parameters({'geometry.l_bc': -0.01}))


@pytest.mark.parametrize('change, named', [
    ({'geometry.x_b1': 0.2142}, 'geometry.x_b1'),
    ({'geometry.l_bb1': 0.0730}, 'geometry.l_bb1'),
    ({'geometry.l_bc': 0.01}, 'geometry.l_bc'),
])
def test_guide_that_cannot_stay_rigid_is_refused(change, named):
    with pytest.raises(GeometryError, match='lower tray guide cannot stay rigid') as caught:
        Linkage(Geometry.from_parameters(change))
    assert named in caught.value.parameters
    assert 'by up to 1 mm' in str(caught.value) or 'by up to 0.2 mm' in str(caught.value) \
        or 'by up to 10 mm' in str(caught.value)


def test_general_case_with_offset_hinge_assembles():
    geometry = Geometry.from_parameters({'geometry.l_bc': 0.015, 'geometry.x_b1': 0.2282})
    report = check_assembly(geometry)
    assert report.guide_error < 1e-15
    assert report.transmission_margin > 0.05
