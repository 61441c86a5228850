# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The material on the decks: mass balance, the classical limits, trends, refusals, the state."""

from dataclasses import replace
import json
import math

import numpy as np
import pytest

from shaker_twin.cli.screening import main as screening
from shaker_twin.model.material.flow import (DeckConveying, FlowState, layer_share, MaterialFlow,
                                             MIN_CONVEYING_SPEED)
from shaker_twin.model.material.live import (amplitude_scale, ConveyingTable, crank_frequency,
                                             MotionEstimate)
from shaker_twin.model.material.prediction import MaterialModel, seating_sizes
from shaker_twin.model.material.properties import (decks_from_parameters,
                                                   material_from_parameters, MaterialError,
                                                   Screen)
from shaker_twin.model.material.screening import (cut_figures, lodged_area, passage_probability,
                                                  passage_rate_per_trial)
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.monitoring.limits import ERROR, OK, WARN

FREQUENCIES = (8.0, 10.0, 12.0)
#: How much better a deck may screen more of the same feed (a sorted bed's blinding, above).
SORTED_BED_SLACK = 1e-3


@pytest.fixture(scope='module')
def model():
    return MaterialModel(Linkage(Geometry.paper()), {}, material_from_parameters({}),
                         decks_from_parameters({}))


@pytest.fixture(scope='module')
def conveying(model):
    return model.conveying(FREQUENCIES)


def _one(conveying, index):
    return {tray: DeckConveying(*(np.atleast_1d(getattr(c, name)[index]) for name in (
        'speed', 'landings', 'sliding', 'peak_tangential_g'))) for tray, c in conveying.items()}


def test_mass_is_conserved_class_by_class_through_the_cascade(model, conveying):
    feeds = np.array([0.001, 0.02, 0.5])
    for index in range(len(FREQUENCIES)):
        one = _one(conveying, index)
        flow = model.flow.steady(feeds, {t: DeckConveying(*(np.repeat(getattr(c, n), 3) for n in (
            'speed', 'landings', 'sliding', 'peak_tangential_g'))) for t, c in one.items()})
        fed = feeds[:, None] * model.material.mass_fractions[None, :]
        np.testing.assert_allclose(flow.trays['upper'].rate_in, fed, rtol=1e-12)
        for tray in TRAYS:
            part = flow.trays[tray]
            np.testing.assert_allclose(part.rate_through + part.rate_over_end, part.rate_in,
                                       rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(flow.trays['intermediate'].rate_in,
                                   flow.trays['upper'].rate_through, rtol=1e-12)
        np.testing.assert_allclose(flow.trays['lower'].rate_in,
                                   flow.trays['intermediate'].rate_through, rtol=1e-12)
        products = sum(flow.product(tray) for tray in TRAYS)
        np.testing.assert_allclose(products, fed, rtol=1e-10, atol=1e-15)


def test_nothing_at_or_above_the_opening_passes_and_a_plain_deck_passes_nothing(model,
                                                                                conveying):
    flow = model.flow.steady(np.full(3, 0.02), conveying)
    sizes = model.material.sizes
    for tray in ('upper', 'intermediate'):
        aperture = model.decks[tray].screen.aperture
        assert np.all(flow.trays[tray].partition[:, sizes >= aperture] == 0.0)
        assert np.all(flow.trays[tray].partition[:, sizes < aperture / 2] > 0.9)
    assert model.decks['lower'].screen.is_plain
    assert np.all(flow.trays['lower'].rate_through == 0.0)
    assert np.all(passage_probability(Screen('none', 0.0, 0.0), sizes) == 0.0)


def test_the_partition_curve_falls_with_size(model, conveying):
    flow = model.flow.steady(np.array([0.02, 0.3, 3.0]), _repeat(_one(conveying, 1), 3))
    for tray in ('upper', 'intermediate'):
        assert np.all(np.diff(flow.trays[tray].partition, axis=1) <= 1e-12)


def _repeat(one, count):
    return {t: DeckConveying(*(np.repeat(getattr(c, n), count) for n in (
        'speed', 'landings', 'sliding', 'peak_tangential_g'))) for t, c in one.items()}


def test_a_deeper_bed_or_a_shorter_deck_screens_no_better(model, conveying):
    feeds = np.geomspace(0.005, 20.0, 12)
    one = _repeat(_one(conveying, 1), len(feeds))
    flow = model.flow.steady(feeds, one)
    for tray in ('upper', 'intermediate'):
        partition = flow.trays[tray].partition
        # a deck screens no better for more of the same feed; the intermediate deck's feed
        # changes its make-up once the upper deck overloads (fewer near-size particles come
        # through to lodge in its openings and blind them), so it is held to this while what
        # arrives keeps its composition
        arriving = flow.trays[tray].rate_in / flow.trays[tray].rate_in.sum(axis=1)[:, None]
        same = np.all(np.abs(np.diff(arriving, axis=0)) < 1e-3, axis=1)
        assert same.sum() >= 4, tray
        assert np.all(np.diff(partition, axis=0)[same] <= SORTED_BED_SLACK), tray
        assert flow.trays[tray].crowded[-1] and not flow.trays[tray].crowded[0]
    # the upper deck's feed is the machine's: monotone at every feed, to a thousandth (in a
    # sorted bed more fines at the screen keep a little more of the lodging oversize off it,
    # and the finest classes pass up to 0.001 better at twice the feed)
    assert np.all(np.diff(flow.trays['upper'].partition, axis=0) <= SORTED_BED_SLACK)
    shorter = {tray: decks_from_parameters({f'trays.{tray}.deck.length': 0.2})[tray]
               for tray in TRAYS}
    short_flow = MaterialFlow(model.material, shorter).steady(np.full(len(feeds), 0.02), one)
    long_flow = model.flow.steady(np.full(len(feeds), 0.02), one)
    assert np.all(short_flow.trays['upper'].partition
                  <= long_flow.trays['upper'].partition + 1e-12)
    assert short_flow.trays['upper'].partition[0, 8] < long_flow.trays['upper'].partition[0, 8]


def test_gaudins_probability_for_one_trial():
    sizes = np.array([0.001, 0.002, 0.003, 0.004, 0.006])
    round_holes = Screen('round', 0.004, 0.4)
    np.testing.assert_allclose(passage_probability(round_holes, sizes),
                               0.4 * np.clip(1 - sizes / 0.004, 0, 1) ** 2)
    slots = Screen('slot', 0.004, 0.5)
    np.testing.assert_allclose(passage_probability(slots, sizes),
                               0.5 * np.clip(1 - sizes / 0.004, 0, 1))
    assert passage_probability(Screen('square', 0.004, 0.5), [0.004])[0] == 0.0
    np.testing.assert_allclose(passage_rate_per_trial(slots, sizes),
                               -np.log(1 - passage_probability(slots, sizes)))


def test_a_single_layer_passes_as_one_particle_after_its_trials():
    # a bed far thinner than a layer: each particle gets r trials a second for L / v seconds,
    # and passes with 1 - (1 - p)**n (the cell model converges to it as the cells shrink)
    material = material_from_parameters({})
    decks = decks_from_parameters({})
    conveying = {tray: DeckConveying(np.array([0.2]), np.array([10.0]), np.array([0.0]),
                                     np.array([3.0])) for tray in TRAYS}
    flow = MaterialFlow(material, decks, cells=4000).steady(np.array([1e-7]), conveying)
    trials = 10.0 * decks['upper'].length / 0.2
    p = passage_probability(decks['upper'].screen, material.sizes)
    np.testing.assert_allclose(flow.trays['upper'].partition[0], 1 - (1 - p) ** trials,
                               atol=2e-3)


def test_the_cells_are_fine_enough(model, conveying):
    coarse = model.flow.steady(np.full(3, 0.02), conveying)
    fine = MaterialFlow(model.material, model.decks, cells=480).steady(
        np.full(3, 0.02), conveying)
    for tray in TRAYS:
        assert np.max(np.abs(coarse.trays[tray].partition - fine.trays[tray].partition)) < 0.01


def test_cut_figures_of_a_known_curve():
    sizes = np.array([0.001, 0.002, 0.004, 0.008])
    figures = cut_figures([1.0, 0.75, 0.25, 0.0], sizes)
    assert figures['d50_m'] == pytest.approx(math.sqrt(0.002 * 0.004))
    assert figures['sharpness'] == pytest.approx(0.5)
    assert cut_figures([0.0, 0.0, 0.0, 0.0], sizes) == {'d50_m': None, 'sharpness': None}


@pytest.mark.parametrize('parameters, says', [
    ({'material.mass_fractions': (0.5, 0.4)}, 'has 2 values for 12 material.sizes'),
    ({'material.sizes': (0.001, 0.002), 'material.mass_fractions': (0.5, 0.4)},
     'must sum to 1, they sum to 0.9'),
    ({'material.sizes': (0.002, 0.001), 'material.mass_fractions': (0.5, 0.5)},
     'strictly ascending'),
    ({'material.sizes': (0.0, 0.001), 'material.mass_fractions': (0.5, 0.5)},
     r'material.sizes\[0\] = 0 is below the minimum'),
    ({'material.sizes': (0.001, math.nan), 'material.mass_fractions': (0.5, 0.5)},
     r'material.sizes\[1\] must be a number'),
    ({'material.bulk_density': 3000.0}, 'bulk_density .* is above material.particle_density'),
])
def test_bad_material_is_refused_with_the_parameter_named(parameters, says):
    with pytest.raises(MaterialError, match=says):
        material_from_parameters(parameters)


@pytest.mark.parametrize('parameters, says', [
    ({'trays.lower.screen.aperture': 0.002}, 'aperture = 0.002 on a plain deck'),
    ({'trays.upper.screen.open_area': 1.5}, 'open_area = 1.5 is above the maximum of 1'),
    ({'trays.upper.screen.open_area': 0.0}, 'open_area must be above 0 for a slot screen'),
    ({'trays.upper.screen.kind': 'mesh'}, 'must be one of none, round, square, slot'),
])
def test_bad_decks_are_refused_with_the_parameter_named(parameters, says):
    with pytest.raises(MaterialError, match=says):
        decks_from_parameters(parameters)


def test_a_tray_at_rest_or_conveying_backwards_is_not_conveyed_and_says_why(model):
    rest = {tray: DeckConveying(np.array([0.0, -0.05]), np.zeros(2), np.zeros(2), np.zeros(2))
            for tray in TRAYS}
    flow = model.flow.steady(np.full(2, 0.02), rest)
    points = model.operating_points(type('P', (), {
        'frequencies': np.array([3.0, 3.0]), 'flow': flow, 'conveying': rest,
        'capacities': {tray: [None, None] for tray in TRAYS}})())
    for point, how in zip(points, ('does not move', 'moves backwards')):
        upper = point['trays']['upper']
        assert not upper['conveyed'] and upper['level'] == ERROR and how in upper['message']
        assert upper['residence_s'] is None and upper['bed_depth_m'] is None
        assert json.dumps(point, allow_nan=False)   # no NaN anywhere
        assert point['trays']['intermediate']['rate_in_kg_s'] == 0.0


def test_at_10_hz_every_tray_conveys_and_screens_at_3_hz_none_conveys(model):
    points = model.operating_points(model.predict([3.0, 10.0], 0.02))
    assert all(not points[0]['trays'][t]['conveyed'] for t in TRAYS)
    assert all(points[1]['trays'][t]['level'] == OK for t in TRAYS), points[1]['trays']
    assert points[1]['trays']['upper']['d50_m'] > points[1]['trays']['intermediate']['d50_m']


def test_a_hole_screen_that_does_not_throw_warns_of_seating(model, conveying):
    holes = decks_from_parameters({'trays.intermediate.screen.kind': 'round',
                                   'trays.intermediate.screen.open_area': 0.35})
    seating = seating_sizes(holes['intermediate'], conveying['intermediate'], 1, 0.5)
    assert seating[0] == 0.003 and 0.005 < seating[1] < 0.02
    # the thrown upper deck lifts seated particles out; a slot deck has no rim along the flow
    assert seating_sizes(holes['intermediate'], conveying['upper'], 1, 0.5) is None
    assert seating_sizes(model.decks['intermediate'], conveying['intermediate'], 1, 0.5) is None
    warned = MaterialModel(model.linkage, {}, model.material, holes)
    point = warned.operating_points(warned.predict([10.0], 0.02, capacities=False))[0]
    assert point['trays']['intermediate']['level'] == WARN
    assert 'seat in the holes' in point['trays']['intermediate']['message']


def test_the_live_state_settles_to_the_steady_flows_and_lags_by_the_residence(model, conveying):
    one = _one(conveying, 1)
    steady = model.flow.steady(np.array([0.02]), one)
    state = FlowState(model.flow)
    state.step(1.0, 0.02, one)
    assert state.rates['lower']['over_end'].sum() == 0.0   # nothing has arrived yet
    residence = sum(float(steady.trays[tray].residence[0]) for tray in TRAYS)
    for _ in range(int(6 * residence)):
        state.step(1.0, 0.02, one)
    for tray in TRAYS:
        np.testing.assert_allclose(state.rates[tray]['over_end'],
                                   steady.trays[tray].rate_over_end[0], rtol=2e-3, atol=1e-9)
        assert state.bed_depth(tray) == pytest.approx(float(steady.trays[tray].bed_depth[0]),
                                                      rel=2e-3)


def test_a_conveying_speed_below_the_floor_piles_up_in_the_live_state(model):
    stopped = {tray: DeckConveying(np.array([MIN_CONVEYING_SPEED / 10]), np.zeros(1),
                                   np.zeros(1), np.zeros(1)) for tray in TRAYS}
    state = FlowState(model.flow)
    for _ in range(10):
        state.step(1.0, 0.02, stopped)
    assert state.held('upper') == pytest.approx(0.2, rel=0.01)


def test_screening_prints_the_contracts_json(capsys):
    assert screening(['--frequency', '10', '--json']) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data['sizes_m']) == 12
    point = data['operating_points'][0]
    assert point['frequency_hz'] == 10.0 and point['feed_rate_kg_s'] == 0.02
    for tray in TRAYS:
        figures = point['trays'][tray]
        for key in ('conveyed', 'speed_m_s', 'residence_s', 'bed_depth_m', 'rate_in_kg_s',
                    'rate_through_kg_s', 'rate_over_end_kg_s', 'partition'):
            assert key in figures, key
        assert len(figures['partition']) == 12
        assert sum(point['products'][tray]['mass_fractions']) == pytest.approx(1.0)
    assert sum(point['products'][t]['rate_kg_s'] for t in TRAYS) == pytest.approx(0.02)


def test_screening_says_which_tray_does_not_convey_and_exits_1(capsys):
    assert screening(['--frequency', '3', '10']) == 1
    captured = capsys.readouterr()
    assert 'at 3 Hz the upper tray: not conveyed' in captured.err
    assert 'at 10 Hz' not in captured.err and '10 Hz, feed 72.0 kg/h' in captured.out


def test_screening_refuses_a_bad_file_in_one_line(tmp_path, capsys):
    path = tmp_path / 'bad.yaml'
    path.write_text('/**:\n  ros__parameters:\n    material:\n      sizes: [0.002, 0.001]\n'
                    '      mass_fractions: [0.5, 0.5]\n')
    assert screening(['--params-file', str(path)]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count('\n') == 0 and 'material.sizes must be strictly ascending' in error
    assert str(path) in error
    path.write_text('/**:\n  ros__parameters:\n    conveying: {friction: 0.4}\n')
    assert screening(['--params-file', str(path)]) == 2
    assert 'conveying.friction is now called material.friction' in capsys.readouterr().err


def test_screening_plots(tmp_path, capsys):
    assert screening(['--frequency', '8', '10', '--plot', str(tmp_path / 'plots')]) == 0
    assert (tmp_path / 'plots' / 'partition.png').stat().st_size > 10_000
    assert (tmp_path / 'plots' / 'products.png').stat().st_size > 10_000


def test_the_crank_gives_the_frequency_and_a_rig_tray_its_amplitude(model):
    stamps = np.arange(20) * 1_000_000 + 10 ** 12
    omega = 2 * math.pi * 10.0
    angles = (omega * stamps * 1e-9) % (2 * math.pi)     # wrapped, as an encoder reports
    assert crank_frequency(stamps, angles, np.full(20, np.nan)) == pytest.approx(10.0, rel=1e-9)
    assert crank_frequency(stamps, angles, np.full(20, omega)) == pytest.approx(10.0, rel=1e-12)
    assert crank_frequency(stamps[:1], angles[:1], np.full(1, np.nan)) is None
    motion = model.motions['upper']
    seconds = np.arange(0.0, 0.4, 0.001)
    phase = (omega * seconds) % (2 * math.pi)
    index = (phase / (2 * math.pi) * len(motion.unit_acceleration)).astype(int)
    measured = 1.1 * omega ** 2 * motion.unit_acceleration[index]
    assert amplitude_scale(motion, 10.0, measured) == pytest.approx(1.1, rel=1e-2)
    assert amplitude_scale(motion, 10.0, np.zeros((400, 2))) is None   # at rest


def test_the_conveying_table_is_the_model_on_its_grid(model):
    table = ConveyingTable(model.conveying, frequencies=[9.0, 10.0, 11.0], scales=[0.9, 1.0])
    exact = model.conveying([10.0])
    looked = table.lookup({tray: MotionEstimate(10.0, 1.0) for tray in TRAYS})
    for tray in TRAYS:
        assert looked[tray].speed[0] == pytest.approx(float(exact[tray].speed[0]), rel=1e-12)
    stopped = table.lookup({'upper': MotionEstimate(0.2, 1.0)})
    assert all(stopped[tray].speed[0] == 0.0 for tray in TRAYS)


def _without_kinetics(material):
    return replace(material, blinding=0.0, percolation_time=0.0, stratification=0.0)


def test_no_blinding_on_a_deck_with_no_particles_that_lodge():
    # lodged_area: a slot takes a to 2a, a hole 0.85a to 1.5a; a deck fed only finer or
    # coarser particles than that passes exactly as with blinding off
    sizes = np.array([0.001, 0.002, 0.003, 0.004, 0.006, 0.009, 0.013])
    slot, holes = Screen('slot', 0.004, 0.5), Screen('round', 0.004, 0.4)
    assert list(lodged_area(slot, sizes) > 0) == [False, False, False, True, True, False, False]
    assert list(lodged_area(holes, sizes) > 0) == [False, False, False, True, False, False, False]
    assert not np.any(lodged_area(Screen('none', 0.0, 0.0), sizes))
    fines = material_from_parameters({'material.sizes': [0.0005, 0.001, 0.002],
                                      'material.mass_fractions': [0.3, 0.4, 0.3]})
    decks = decks_from_parameters({})
    blinded = MaterialFlow(fines, decks)
    free = MaterialFlow(replace(fines, blinding=0.0), decks)
    assert not blinded.blinds('upper')   # 6 mm slots: nothing from 6 to 12 mm
    mass = np.array([[0.01, 0.02, 0.01]])
    np.testing.assert_array_equal(blinded.passing_share('upper', mass),
                                  free.passing_share('upper', mass))


def test_lodged_particles_take_open_area_and_more_of_them_take_more(model):
    flow = model.flow
    assert flow.blinds('upper') and flow.blinds('intermediate') and not flow.blinds('lower')
    near = np.zeros(len(model.material.sizes))
    near[model.material.sizes >= 0.006] = 1.0           # lodging in the upper deck's slots
    shares = [float(flow.passing_share('upper', scale * near[None, :] * 1e-4)[0, 0])
              for scale in (0.1, 1.0, 3.0)]
    assert shares[0] > shares[1] > shares[2] > 0.0
    free = MaterialFlow(_without_kinetics(model.material), model.decks)
    assert float(free.passing_share('upper', 0.1 * near[None, :] * 1e-4)[0, 0]) == 1.0


def test_a_monolayer_has_no_stratification_delay_and_a_deeper_bed_more(model):
    # a mixed bed, so that only the delay differs between the classes
    mixed_bed = replace(model.material, stratification=0.0)
    flow = MaterialFlow(mixed_bed, model.decks)
    free = MaterialFlow(replace(mixed_bed, percolation_time=0.0), model.decks)
    constants = np.ones((1, len(model.material.sizes)))
    cell = model.decks['upper'].width * model.decks['upper'].length / flow.cells
    layer_mass = model.material.bulk_density * cell * 0.0008   # thinner than a 0.8 mm layer
    fine = np.zeros(len(model.material.sizes))
    fine[1] = 1.0                                            # 0.8 mm particles only
    np.testing.assert_array_equal(flow.passing_rates('upper', layer_mass * fine[None, :],
                                                     constants),
                                  free.passing_rates('upper', layer_mass * fine[None, :],
                                                     constants))
    deep = model.material.mass_fractions[None, :] * model.material.bulk_density * cell * 0.03
    delayed = flow.passing_rates('upper', deep, constants)[0]
    mixed = free.passing_rates('upper', deep, constants)[0]
    assert np.all(delayed < mixed)
    # a smaller particle sifts down sooner: less of its rate is lost
    assert np.all(np.diff(delayed / mixed) < 0.0)


def test_stratification_fills_the_screen_with_the_finest_first_and_leaves_a_monolayer_alone(model):
    cell = model.decks['upper'].width * model.decks['upper'].length / model.flow.cells
    deep = model.material.mass_fractions[None, :] * model.material.bulk_density * cell * 0.03
    mixed, half, sorted_ = (MaterialFlow(replace(_without_kinetics(model.material),
                                                 stratification=level), model.decks)
                            for level in (0.0, 0.5, 1.0))
    # mixed: every class has a layer's share of its mass at the screen (lambda / H)
    depth, layer = mixed.bed('upper', deep)
    np.testing.assert_allclose(mixed.passing_share('upper', deep)[0],
                               np.full(len(model.material.sizes), layer[0] / depth[0]),
                               rtol=1e-12)
    # sorted: the finest are at the screen whole, the coarsest not at all, and the layer at the
    # screen holds a layer's depth of bed
    shares = sorted_.passing_share('upper', deep)[0]
    assert shares[0] == 1.0 and shares[-1] == 0.0 and np.all(np.diff(shares) <= 0.0)
    heights = deep[0] * mixed._per_depth['upper']
    assert float(shares @ heights) == pytest.approx(layer[0], rel=1e-12)
    # between the two, linearly
    np.testing.assert_allclose(half.passing_share('upper', deep)[0],
                               0.5 * (mixed.passing_share('upper', deep)[0] + shares),
                               rtol=1e-12)
    # a monolayer is all at the screen, however sorted
    sparse = deep * (0.5 * layer[0] / depth[0])
    for flow in (mixed, half, sorted_):
        np.testing.assert_array_equal(flow.passing_share('upper', sparse),
                                      np.ones_like(sparse))


def test_a_rolling_particle_is_guided_into_an_opening_it_fits_and_a_sliding_one_is_not():
    from shaker_twin.model.material.conveying import LAYER_ROLLING_HINDRANCE
    from shaker_twin.model.material.screening import self_centring, sliding_capture
    sizes = np.array([0.001, 0.003, 0.0044, 0.0045, 0.006])
    # never rolls (mu_r >= mu): Gaudin's law and the swept band, exactly
    assert self_centring(0.5, 0.5, LAYER_ROLLING_HINDRANCE) == 0.0
    assert self_centring(0.5, 1.0, LAYER_ROLLING_HINDRANCE) == 0.0
    free = self_centring(0.5, 0.0, LAYER_ROLLING_HINDRANCE)
    assert free == pytest.approx(1.0 - LAYER_ROLLING_HINDRANCE)
    assert 0.0 < self_centring(0.5, 0.05, LAYER_ROLLING_HINDRANCE) < free
    for screen in (Screen('round', 0.0045, 0.4), Screen('slot', 0.0045, 0.5)):
        gaudin = passage_probability(screen, sizes)
        np.testing.assert_array_equal(passage_probability(screen, sizes, 0.0), gaudin)
        rolling = passage_probability(screen, sizes, free)
        # more for everything that fits, most for the near-size, and never for d >= a
        assert np.all(rolling[:3] > gaudin[:3])
        assert rolling[2] / gaudin[2] > rolling[0] / gaudin[0]
        assert np.all(rolling[3:] == 0.0) and np.all(sliding_capture(screen, sizes, free)[3:]
                                                     == 0.0)
    # a slot guides across its gap only: half of a hole's guidance (screening.SLOT_GUIDANCE)
    slots = Screen('slot', 0.0045, 0.5)
    np.testing.assert_allclose(passage_probability(slots, sizes[:3], free),
                               0.5 * (1.0 - (1.0 - 0.5 * free) * sizes[:3] / 0.0045), rtol=1e-12)
    holes = Screen('round', 0.0045, 0.4)
    np.testing.assert_allclose(sliding_capture(holes, sizes[:3]),
                               (0.0045 - sizes[:3]) / holes.pitch ** 2, rtol=1e-12)


def test_a_rolling_material_conveys_as_a_layer_when_sparse_and_the_live_state_agrees(model):
    rolling = model.with_material(replace(model.material, rolling_friction=0.1,
                                          restitution=0.3))
    assert rolling.rolls_or_bounces and not model.rolls_or_bounces
    frequencies = np.array([10.0])
    conveying, steady = rolling.steady_conveying(frequencies, np.array([0.02]))
    layer = rolling.conveying(frequencies)
    bed = rolling.conveying(frequencies, bed=True)
    for tray in TRAYS:
        share = float(layer_share(steady.trays[tray].bed_depth, steady.trays[tray].layer)[0])
        # the figures used lie between the layer's and the bed's, by the deck's depth
        expected = share * layer[tray].speed[0] + (1 - share) * bed[tray].speed[0]
        assert float(conveying[tray].speed[0]) == pytest.approx(expected, rel=1e-3)
    # the live state, stepped with the blend by its own depth, settles where screening does
    state = FlowState(rolling.flow)
    residence = sum(float(steady.trays[tray].residence[0]) for tray in TRAYS)
    for _ in range(int(6 * residence)):
        now = {tray: layer[tray].blend(bed[tray], state.layer_share(tray)) for tray in TRAYS}
        state.step(1.0, 0.02, now)
    for tray in TRAYS:
        np.testing.assert_allclose(state.rates[tray]['over_end'],
                                   steady.trays[tray].rate_over_end[0], rtol=0.02, atol=1e-6)
