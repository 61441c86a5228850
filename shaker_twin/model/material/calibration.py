# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The material's coefficients fitted to what a rig delivered, or to DEM runs.

Two kinds of data (``calibrate_material``, docs/material.md "Fitting the model to your
material"):

- a **sieve analysis of the products** (:func:`read_sieve`): per run, the crank frequency,
  the feed rate and duration, and the mass of each size class collected from each of the three
  products. The model is fitted to each class's split among the products (the share of the
  class's feed each product took): what a sieve analysis measures well whatever was lost in
  handling. A run may add each tray's bed speed (a marked particle timed over the deck):
  the products depend on rolling and bounce only where the screens leave passage incomplete
  (short decks, heavy feed), the bed speed always does;
- **DEM conveying runs** (:func:`read_dem_results`, the results ``benchmarks/dem`` writes):
  each run's bed speed, one layer or a bed, against the model's.

Every residual is in units of its own noise: a split over the sieve's noise (the file's
``noise``, else :data:`SIEVE_NOISE`), a speed over the conveying goal's tolerance (10 % or
2 mm/s). The fit misses its data when their RMS is above :data:`MISS_FACTOR`.

The fit is scipy's bounded least squares (trust region) on forward-difference Jacobians, with
standard errors from the residuals (:func:`shaker_twin.model.fitting.fit_errors`). A
coefficient the data cannot determine is held at its start and named with the reason: one
the data do not depend on (a tenth of its range moves them by under a tenth of their noise),
one whose error either side would span half its range, or one of a pair the data cannot tell
apart.
"""

from dataclasses import dataclass, field, replace
import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares
from scipy.special import log_ndtr

from shaker_twin.model.errors import ModelError
from shaker_twin.model.fitting import fit_errors, FitParameter, INSEPARABLE
from shaker_twin.model.material.flow import CASCADE, layer_share
from shaker_twin.model.material.prediction import MaterialModel
from shaker_twin.model.material.properties import Material, MATERIAL_PARAMETERS
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.mechanism.speed_law import MAX_FREQUENCY_HZ

#: What ``calibrate_material`` fits unless told otherwise, and everything it can fit.
DEFAULT_COEFFICIENTS = ('material.rolling_friction', 'material.restitution')
FITTABLE = ('material.rolling_friction', 'material.restitution', 'material.friction',
            'material.blinding', 'material.percolation_time', 'material.stratification')
#: Where a fitted coefficient is looked for, where the parameter's own reach is wider than
#: any material's (friction 0..100, a percolation time of 100 s, a blinding of 20).
FIT_BOUNDS = {'material.friction': (0.02, 3.0), 'material.percolation_time': (0.0, 10.0),
              'material.blinding': (0.0, 5.0)}
#: How far the products' total may be from the feed (rate times duration) before the file is
#: refused: material lost or gained in handling beyond this is not a sieve analysis of the run.
BALANCE_TOLERANCE = 0.05
#: The scatter of a class's split among the products that sieving and sampling leave (a share
#: of the class's mass), unless the file or the command says another.
SIEVE_NOISE = 0.02
#: Classes that are less than this share of a run's feed are not fitted (too few grains).
MIN_CLASS_SHARE = 0.005
#: The forward-difference step of the Jacobian, a share of each coefficient's range: above
#: the point mass's own scatter between neighbouring values (its settling tolerance).
STEP_SHARE = 0.02
#: The kinds of residual (:meth:`MaterialCalibration.row_variance`): a class's split among the
#: products, a split weighed as zero (censored, :func:`_split_residuals`), a bed speed.
SPLIT, CENSORED, SPEED = 0, 1, 2
#: A censored residual's square where the prediction is zero: ``-2 ln(1/2)``.
CENSORED_FLOOR = 2.0 * math.log(2.0)
#: A kind of residual with fewer rows than this takes the pooled variance (too few to say).
MIN_KIND_ROWS = 5
#: A fit misses its data when the RMS residual is this many times the data's noise.
MISS_FACTOR = 2.0
#: The fit starts from the best point of a grid of this many values per coefficient over its
#: range (the start among them): bouncing makes the residuals rough, and a local solver
#: started far off can stall on a ridge.
GRID_VALUES = 5
#: Each standard error is also read from the residuals' profile over this share of the
#: coefficient's range either side, in this many steps, and the larger is reported: where the
#: model's response is rough (bouncing), a forward difference over STEP_SHARE sees a slope
#: that is not there, and so would a parabola through three points.
PROFILE_SHARE, PROFILE_STEPS = 0.5, 41
#: Where that profile finds a lower cost than the solver's end, the solver starts again from
#: it, at most this many times.
RESTARTS = 3
#: The second, finer profile reaches this many of the Jacobian's standard errors either side:
#: a rough cost shows there what a coarse scan over the range steps across.
PROFILE_NEAR = 10.0
#: Why a coefficient is held that the data do not depend on (the start of its reason).
INSENSITIVE = 'the data do not depend on it'
#: The DEM conveying goal's tolerance: 10 % of the DEM speed, or 2 mm/s.
DEM_RELATIVE, DEM_ABSOLUTE = 0.10, 0.002

_SPECS = {spec.name: spec for spec in MATERIAL_PARAMETERS}


class CalibrationInputError(ModelError):
    """Data ``calibrate_material`` cannot fit to; the message names the file, run and field."""


@dataclass(frozen=True)
class SieveRun:
    """One rig run's sieve analysis: operating point and each product's mass per class [kg]."""

    number: int
    frequency_hz: float
    feed_rate_kg_s: float
    duration_s: float
    feed_mass_fractions: np.ndarray
    products_kg: dict[str, np.ndarray]
    bed_speed_m_s: dict[str, float] = field(default_factory=dict)

    @property
    def fed_kg(self) -> np.ndarray:
        """Return the mass of each class fed during the run [kg]."""
        return self.feed_rate_kg_s * self.duration_s * self.feed_mass_fractions

    def splits(self) -> np.ndarray:
        """Return each class's share taken by each product (3, classes), CASCADE's order.

        NaN where a class was not found in any product.
        """
        masses = np.stack([self.products_kg[tray] for tray in CASCADE])
        total = masses.sum(axis=0)
        with np.errstate(invalid='ignore', divide='ignore'):
            return np.where(total > 0.0, masses / total, np.nan)


@dataclass(frozen=True)
class DemSpeed:
    """One DEM conveying run: where, how deep, its speed and its material.

    ``layer_share``: a layer's share of the bed, ``min(1, lambda / H)`` (the sphere size over
    the run's mean bed depth, else one over its layers), which blends the model's layer and
    bed figures as the flow model does.
    """

    name: str
    tray: str
    frequency_hz: float
    layers: int
    speed: float
    halves: tuple[float, float]
    material: dict
    layer_share: float = 1.0


def _number(value, where: str, low: float = 0.0, high: float = math.inf,
            open_low: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CalibrationInputError(f'{where}: must be a number, not {value!r}')
    if value < low or (open_low and value == low) or value > high:
        bound = f'above {low:g}' if open_low else f'at least {low:g}'
        reach = f' and at most {high:g}' if math.isfinite(high) else ''
        raise CalibrationInputError(f'{where}: {value:g} must be {bound}{reach}')
    return float(value)


def _numbers(values, where: str, count: int) -> np.ndarray:
    if not isinstance(values, (list, tuple)):
        raise CalibrationInputError(f'{where}: must be a list of {count} numbers, one per class')
    if len(values) != count:
        raise CalibrationInputError(f'{where}: {len(values)} values for {count} size classes')
    result = np.array([_number(value, f'{where}[{index}]', open_low=False)
                       for index, value in enumerate(values)])
    return result


def read_sieve(data: Any, source: str, sizes: np.ndarray, feed_fractions: np.ndarray,
               balance_tolerance: float = BALANCE_TOLERANCE) -> list[SieveRun]:
    """Return the runs of a sieve file's contents (docs/material.md has the format).

    ``sizes`` and ``feed_fractions`` are the parameters file's classes and feed. Raises
    :class:`CalibrationInputError` naming ``source``, the run and the field: classes that
    differ from the parameters', a run without a frequency, masses that are negative or whose
    total is off the feed by more than ``balance_tolerance``.
    """
    if not isinstance(data, Mapping):
        raise CalibrationInputError(f'{source}: a sieve file is a mapping with sizes_m and runs')
    unknown = sorted(set(data) - {'sizes_m', 'runs', 'noise'})
    if unknown:
        raise CalibrationInputError(f'{source}: unknown field {unknown[0]!r} (a sieve file has '
                                    'sizes_m, runs and, optionally, noise)')
    if 'sizes_m' not in data:
        raise CalibrationInputError(f'{source}: sizes_m: missing (the size classes, m)')
    classes = len(sizes)
    given = data['sizes_m']
    if not isinstance(given, (list, tuple)) or len(given) != classes or not np.allclose(
            [_number(value, f'{source}: sizes_m') for value in given], sizes, rtol=1e-6,
            atol=0.0):
        shown = ', '.join(f'{size * 1000:g}' for size in sizes)
        raise CalibrationInputError(
            f'{source}: sizes_m: the classes must equal material.sizes of the parameters file '
            f'({classes} classes: {shown} mm)')
    runs = data.get('runs')
    if not isinstance(runs, list) or not runs:
        raise CalibrationInputError(f'{source}: runs: missing or empty (a list of runs)')
    result = []
    for number, run in enumerate(runs, start=1):
        where = f'{source}: run {number}'
        if not isinstance(run, Mapping):
            raise CalibrationInputError(f'{where}: must be a mapping')
        unknown = sorted(set(run) - {'frequency_hz', 'feed_rate_kg_s', 'duration_s',
                                     'feed_mass_fractions', 'products_kg', 'bed_speed_m_s',
                                     'name'})
        if unknown:
            raise CalibrationInputError(f'{where}: unknown field {unknown[0]!r}')
        for name in ('frequency_hz', 'feed_rate_kg_s', 'duration_s', 'products_kg'):
            if name not in run:
                raise CalibrationInputError(f'{where}: {name}: missing')
        frequency = _number(run['frequency_hz'], f'{where}: frequency_hz', high=MAX_FREQUENCY_HZ)
        feed_rate = _number(run['feed_rate_kg_s'], f'{where}: feed_rate_kg_s')
        duration = _number(run['duration_s'], f'{where}: duration_s')
        fractions = feed_fractions
        if 'feed_mass_fractions' in run:
            fractions = _numbers(run['feed_mass_fractions'], f'{where}: feed_mass_fractions',
                                 classes)
            total = float(fractions.sum())
            if abs(total - 1.0) > 1e-3:
                raise CalibrationInputError(f'{where}: feed_mass_fractions: sum to {total:.4g}, '
                                            'not 1')
            fractions = fractions / total
        products = run['products_kg']
        if not isinstance(products, Mapping) or set(products) != set(TRAYS):
            raise CalibrationInputError(f'{where}: products_kg: must give upper, intermediate '
                                        'and lower (kg per class of each product)')
        masses = {tray: _numbers(products[tray], f'{where}: products_kg.{tray}', classes)
                  for tray in CASCADE}
        collected = sum(float(mass.sum()) for mass in masses.values())
        fed = feed_rate * duration
        off = abs(collected - fed) / fed
        if off > balance_tolerance:
            raise CalibrationInputError(
                f'{where}: products_kg: the products hold {collected:.4g} kg, the feed was '
                f'{fed:.4g} kg ({feed_rate:g} kg/s for {duration:g} s): {off * 100:.1f} % off, '
                f'more than the balance tolerance of {balance_tolerance * 100:g} %')
        speeds = run.get('bed_speed_m_s', {})
        if not isinstance(speeds, Mapping) or not set(speeds) <= set(TRAYS):
            raise CalibrationInputError(f'{where}: bed_speed_m_s: must map trays (upper, '
                                        'intermediate, lower) to speeds, m/s')
        bed_speeds = {tray: _number(speed, f'{where}: bed_speed_m_s.{tray}', low=-10.0,
                                    high=10.0) for tray, speed in speeds.items()}
        result.append(SieveRun(number, frequency, feed_rate, duration,
                               np.asarray(fractions, dtype=np.float64), masses, bed_speeds))
    return result


def sieve_noise(data: Mapping, source: str) -> float | None:
    """Return the sieve file's own ``noise`` (a class split's scatter), or None."""
    if 'noise' not in data:
        return None
    return _number(data['noise'], f'{source}: noise', high=1.0)


def _dem_layer_share(result: dict, layers: int) -> float:
    """Return a DEM run's layer share: its sphere size over its mean depth, else 1 / layers."""
    depths, sizes = result.get('block_depths_m'), result.get('sizes')
    numbers = (int, float)
    if layers > 1 and isinstance(depths, list) and depths and isinstance(sizes, list) and sizes \
            and all(isinstance(value, numbers) and value > 0.0 for value in [*depths, *sizes]):
        return float(layer_share(float(np.mean(depths)), float(np.mean(sizes))))
    return 1.0 / max(layers, 1)


def read_dem_results(folder: str | Path, only: str = '') -> list[DemSpeed]:
    """Return the DEM conveying runs in ``folder`` (``benchmarks/dem``'s results) named ``only``.

    Each result's case is read from the ``cases`` folder beside it. Raises
    :class:`CalibrationInputError` naming the file and field: a file of another format, no
    conveying run, runs of different materials.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise CalibrationInputError(f'{folder}: not a folder of DEM results')
    speeds = []
    for path in sorted(folder.glob('*.json')):
        try:
            result = json.loads(path.read_text(encoding='utf-8'))
        except (OSError, ValueError) as error:
            raise CalibrationInputError(f'{path}: not JSON: {error}') from None
        if not isinstance(result, dict) or 'case' not in result:
            raise CalibrationInputError(f'{path}: case: missing (not a result benchmarks/dem '
                                        'writes)')
        name = str(result['case'])
        if not name.startswith('conveying-') or only not in name:
            continue
        blocks = result.get('block_speeds_m_s')
        if not isinstance(blocks, list) or len(blocks) < 2 or not all(
                isinstance(value, (int, float)) for value in blocks):
            raise CalibrationInputError(f'{path}: block_speeds_m_s: missing or not a list of '
                                        'speeds (not a result benchmarks/dem writes)')
        case_path = folder.parent / 'cases' / f'{name}.json'
        try:
            case = json.loads(case_path.read_text(encoding='utf-8'))
        except (OSError, ValueError):
            raise CalibrationInputError(f'{path}: its case {case_path} cannot be read') from None
        parts = name.split('-')
        if len(parts) < 5 or parts[1] not in TRAYS or not parts[-1].endswith('layer'):
            raise CalibrationInputError(f'{path}: case: {name!r} is not conveying-<tray>-<f>hz-'
                                        '<material>-<n>layer')
        for key in ('frequency_hz', 'material'):
            if key not in case:
                raise CalibrationInputError(f'{case_path}: {key}: missing')
        half = len(blocks) // 2
        layers = int(parts[-1][:-len('layer')])
        speeds.append(DemSpeed(name, parts[1], float(case['frequency_hz']), layers,
                               float(np.mean(blocks)),
                               (float(np.mean(blocks[:half])), float(np.mean(blocks[half:]))),
                               dict(case['material']), _dem_layer_share(result, layers)))
    if not speeds:
        raise CalibrationInputError(f'{folder}: no DEM conveying results'
                                    + (f' whose name contains {only!r}' if only else ''))
    frictions = {float(run.material.get('friction', math.nan)) for run in speeds}
    if len(frictions) > 1:
        raise CalibrationInputError(
            f'{folder}: the runs are of several materials (friction '
            + ', '.join(f'{value:g}' for value in sorted(frictions)) + '): choose one with --only')
    return speeds


@dataclass
class Coefficient:
    """One coefficient's fit: start, fitted value, standard error, or why it was held."""

    name: str
    start: float
    fitted: float
    std_error: float | None
    held: bool
    why: str = ''

    def as_dict(self) -> dict:
        """Return the report's entry."""
        entry: dict = {'start': self.start, 'fitted': self.fitted, 'std_error': self.std_error,
                       'held': self.held}
        if self.held:
            entry['why'] = self.why
        return entry


@dataclass
class MaterialFit:
    """What a fit found: its coefficients, and the RMS residual before and after it.

    The residuals are in units of the data's noise (module doc).
    """

    coefficients: list[Coefficient]
    residual_before: float
    residual_after: float
    converged: bool
    message: str
    warnings: list[str] = field(default_factory=list)

    @property
    def misses(self) -> bool:
        """Return whether the fitted model still misses the data by more than their noise."""
        return self.residual_after > MISS_FACTOR

    def values(self) -> dict[str, float]:
        """Return the fitted value of every coefficient (held ones at their start)."""
        return {coefficient.name: coefficient.fitted for coefficient in self.coefficients}


def _split_residuals(predicted: np.ndarray, measured: np.ndarray, noise: float) -> np.ndarray:
    """Return splits' residuals in units of the noise; a weighed zero as a censored one.

    A sieve never weighs less than nothing: a class a product holds none of reads zero
    whatever the scatter, so a plain residual there would pull the fit towards predicting
    some (the mean of the scatter cut at zero is 0.4 of the noise above it). A zero is a
    reading "at most zero" instead: its residual is ``sqrt(-2 ln Phi(-p/noise))`` for a
    predicted share ``p``, the censored normal's likelihood (Tobit): smooth, ``sqrt(2 ln 2)``
    where the prediction is none too, and near ``p/noise`` once it is well above zero.
    """
    residuals = (predicted - measured) / noise
    weighed_zero = measured == 0.0
    if np.any(weighed_zero):
        residuals[weighed_zero] = np.sqrt(-2.0 * log_ndtr(-predicted[weighed_zero] / noise))
    return residuals


def _deviance(residuals: np.ndarray, kinds: np.ndarray) -> np.ndarray:
    """Return residuals with each weighed zero's taken as its excess over a zero prediction."""
    censored = kinds == CENSORED
    if not np.any(censored):
        return residuals
    result = np.array(residuals, dtype=np.float64)
    result[censored] = np.sqrt(np.maximum(residuals[censored] ** 2 - CENSORED_FLOOR, 0.0))
    return result


def speed_residual(model: float, measured: float) -> float:
    """Return a speed's miss in units of the conveying goal's tolerance (10 % or 2 mm/s)."""
    return (model - measured) / max(DEM_RELATIVE * abs(measured), DEM_ABSOLUTE)


class MaterialCalibration:
    """The material's coefficients against a sieve analysis or DEM runs (module doc)."""

    def __init__(self, model: MaterialModel, names: Sequence[str],
                 sieve: Sequence[SieveRun] = (), dem: Sequence[DemSpeed] = (),
                 noise: float = SIEVE_NOISE):
        unknown = [name for name in names if name not in FITTABLE]
        if unknown:
            raise CalibrationInputError(f'{unknown[0]}: cannot be fitted (calibrate_material '
                                        'fits ' + ', '.join(FITTABLE) + ')')
        if bool(sieve) == bool(dem):
            raise ValueError('a calibration takes a sieve analysis or DEM runs, one of them')
        self.model = model
        self.sieve, self.dem = list(sieve), list(dem)
        self.noise = noise
        material = model.material
        self.parameters = []
        for name in names:
            spec = _SPECS[name]
            start = float(getattr(material, name.split('.', 1)[1]))
            reach = (float(spec.minimum or 0.0), float(spec.maximum or 1.0))
            if name in FIT_BOUNDS:
                lower, upper = FIT_BOUNDS[name]
            elif name == 'material.rolling_friction' and 'material.friction' not in names:
                # at or above the friction a particle never rolls: one value stands for all
                lower, upper = 0.0, min(reach[1], material.friction)
                start = min(start, 0.9 * upper)
            else:
                lower, upper = reach
            self.parameters.append(FitParameter(name, min(max(start, lower), upper),
                                                spec.unit, lower, upper))
        self._cache: dict[tuple, np.ndarray] = {}
        #: each sieve run's measured splits and which are fitted (the data's, made once)
        self._measured_splits = [self._measured(run) for run in self.sieve]

    def _material(self, values: Mapping[str, float]) -> Material:
        changes: dict[str, Any] = {name.split('.', 1)[1]: float(value)
                                   for name, value in values.items()}
        return replace(self.model.material, **changes)

    def _named(self, values: Sequence[float] | np.ndarray,
               names: Sequence[str]) -> dict[str, float]:
        fixed = {p.name: p.nominal for p in self.parameters}
        fixed.update(zip(names, (float(value) for value in values)))
        return fixed

    def sieve_splits(self, values: Mapping[str, float]) -> list[tuple[np.ndarray, dict]]:
        """Return each sieve run's predicted split of each class among the products (3, C).

        Each with the trays' bed speeds [m/s] (a dict by tray).
        """
        material = self._material(values)
        groups: dict[tuple, list[SieveRun]] = {}
        for run in self.sieve:
            groups.setdefault(tuple(run.feed_mass_fractions), []).append(run)
        splits: dict[int, tuple[np.ndarray, dict]] = {}
        for fractions, runs in groups.items():
            model = self.model.with_material(replace(material,
                                                     mass_fractions=np.array(fractions)))
            conveying, flow = model.steady_conveying(
                np.array([run.frequency_hz for run in runs]),
                np.array([run.feed_rate_kg_s for run in runs]))
            fed = flow.feed_rate[:, None] * np.array(fractions)[None, :]
            products = np.stack([flow.product(tray) for tray in CASCADE], axis=1)
            with np.errstate(invalid='ignore', divide='ignore'):
                share = np.where(fed[:, None, :] > 0.0, products / fed[:, None, :], 0.0)
            for index, run in enumerate(runs):
                splits[run.number] = (share[index], {tray: float(conveying[tray].speed[index])
                                                     for tray in TRAYS})
        return [splits[run.number] for run in self.sieve]

    def dem_speeds(self, values: Mapping[str, float]) -> np.ndarray:
        """Return the model's speed for each DEM run [m/s]."""
        model = self.model.with_material(self._material(values))
        frequencies = np.array([run.frequency_hz for run in self.dem])
        layer, bed = model.conveying(frequencies), model.conveying(frequencies, bed=True)
        shares = np.array([run.layer_share for run in self.dem])
        blended = {tray: layer[tray].blend(bed[tray], shares) for tray in TRAYS}
        return np.array([blended[run.tray].speed[index] for index, run in enumerate(self.dem)])

    def _residuals(self, values: Mapping[str, float]) -> np.ndarray:
        key = tuple(sorted(values.items()))
        if key not in self._cache:
            if self.sieve:
                parts = []
                for run, (measured, used), (predicted, speeds) in zip(
                        self.sieve, self._measured_splits, self.sieve_splits(values)):
                    parts.append(_split_residuals(predicted[used], measured[used],
                                                  self.noise))
                    parts.append(np.array([speed_residual(speeds[tray], measured_speed)
                                           for tray, measured_speed in
                                           run.bed_speed_m_s.items()]))
                self._cache[key] = np.concatenate(parts)
            else:
                self._cache[key] = np.array([
                    speed_residual(model, run.speed)
                    for model, run in zip(self.dem_speeds(values), self.dem)])
        return self._cache[key]

    @staticmethod
    def _measured(run: SieveRun) -> tuple[np.ndarray, np.ndarray]:
        """Return a run's measured splits (3, C) and which of them are fitted (3, C).

        A class is fitted where it had enough grains and was found; of its three shares, which
        sum to one, the two the product that took most of it leaves: the third says nothing
        they do not, and would count each miss twice (and a scatter cut at zero in the
        others again, as a share below one).
        """
        measured = run.splits()
        used = ((run.feed_mass_fractions >= MIN_CLASS_SHARE)
                & np.isfinite(measured).all(axis=0))
        fitted = np.repeat(used[None, :], len(CASCADE), axis=0)
        largest = np.argmax(np.nan_to_num(measured, nan=0.0), axis=0)
        fitted[largest, np.arange(measured.shape[1])] = False
        return measured, fitted

    def _row_kinds(self) -> np.ndarray:
        """Return each residual's kind: SPLIT, CENSORED (a mass weighed as none) or SPEED."""
        if not self.sieve:
            return np.full(len(self.dem), SPEED)
        parts = []
        for run, (measured, used) in zip(self.sieve, self._measured_splits):
            parts.append(np.where(measured[used] == 0.0, CENSORED, SPLIT))
            parts.append(np.full(len(run.bed_speed_m_s), SPEED))
        return np.concatenate(parts)

    def row_variance(self, residuals: np.ndarray, parameters: int) -> np.ndarray:
        """Return each residual's variance, estimated from the fitted residuals of its kind.

        A split and a bed speed scatter differently (a sieve's noise against a timed
        particle's), and a speed's residual is in units of a tolerance, not of its scatter:
        each kind's variance is its own residuals' mean square (per degree of freedom, the
        ``parameters`` shared among the rows). A weighed zero (CENSORED) takes the splits'.
        Kinds with fewer than MIN_KIND_ROWS rows take the pooled variance.
        """
        kinds = self._row_kinds()
        count = len(residuals)
        dof = max(count - parameters, 1)
        pooled = float(np.sum(_deviance(residuals, kinds) ** 2)) / dof
        variance = np.full(count, pooled)
        for kind, rows in ((SPLIT, kinds != SPEED), (SPEED, kinds == SPEED)):
            scattered = kinds == kind
            number = int(np.count_nonzero(scattered))
            if number >= MIN_KIND_ROWS:
                share = max(number - parameters * number / count, 1.0)
                variance[rows] = float(np.sum(residuals[scattered] ** 2)) / share
        return variance

    def residuals(self, values: Sequence[float] | np.ndarray,
                  names: Sequence[str]) -> np.ndarray:
        """Return the residuals with ``names`` at ``values`` and the rest at their start."""
        return self._residuals(self._named(values, names))

    def jacobian(self, values: Sequence[float] | np.ndarray,
                 names: Sequence[str]) -> np.ndarray:
        """Return the residuals' forward-difference Jacobian in ``names`` at ``values``."""
        base = self.residuals(values, names)
        columns = []
        for index, name in enumerate(names):
            parameter = self._parameter(name)
            step = STEP_SHARE * (parameter.upper - parameter.lower)
            if values[index] + step > parameter.upper:
                step = -step
            moved = np.array(values, dtype=np.float64)
            moved[index] += step
            columns.append((self.residuals(moved, names) - base) / step)
        return np.column_stack(columns) if columns else np.zeros((len(base), 0))

    def _parameter(self, name: str) -> FitParameter:
        return next(p for p in self.parameters if p.name == name)

    def rms(self, values: Mapping[str, float]) -> float:
        """Return the RMS residual at ``values``, in units of the data's noise.

        A weighed zero adds how far the prediction is above it (its deviance) but is not
        counted among the residuals it is the mean of: where the prediction is zero too it
        says nothing, and a model that fits reads about one whatever the share of zeros.
        """
        kinds = self._row_kinds()
        residuals = _deviance(self._residuals(values), kinds)
        counted = int(np.count_nonzero(kinds != CENSORED))
        return float(np.sqrt(np.sum(residuals ** 2) / counted)) if counted else 0.0

    def fit(self) -> MaterialFit:
        """Fit the coefficients that the data determine; hold the others (module doc)."""
        start = {p.name: p.nominal for p in self.parameters}
        initial = dict(start)
        held: dict[str, str] = {}
        warnings: list[str] = []
        names = [p.name for p in self.parameters]
        held.update(self._insensitive(names, start))
        # a coefficient the data do not depend on at the start may matter where the others
        # are fitted (a material that rolls into every opening shows no bounce; one fitted to
        # roll less does): each is looked at again there, once
        looked_again = False
        converged, message = True, 'nothing to fit'
        errors = None
        while True:
            active = [name for name in names if name not in held]
            if not active:
                fitted = dict(start)
                break
            lower = np.array([self._parameter(name).lower for name in active])
            upper = np.array([self._parameter(name).upper for name in active])
            point = self._grid_start(active, start)
            for _ in range(RESTARTS + 1):
                solution = least_squares(
                    lambda x: self.residuals(x, active), point,
                    jac=lambda x: self.jacobian(x, active), bounds=(lower, upper),
                    method='trf', x_scale=upper - lower, xtol=1e-6, ftol=1e-9, gtol=1e-9,
                    max_nfev=60)
                jacobian = self.jacobian(solution.x, active)
                fitted_residuals = self.residuals(solution.x, active)
                curvature = fit_errors(jacobian, fitted_residuals,
                                       self.row_variance(fitted_residuals, len(active)))
                profile, better = self._profile_errors(solution.x, active, curvature.variance,
                                                       curvature.std_error)
                if better is None:
                    break
                # the profile found a lower cost than where the solver stopped (a narrow
                # valley between the grid's points that a forward difference steps across):
                # the solver starts again from there
                point = better
            fitted = self._named(solution.x, active)
            converged, message = bool(solution.success), str(solution.message)
            errors = replace(curvature, std_error=np.maximum(curvature.std_error, profile))
            worst = self._undetermined(active, errors)
            if worst is not None:
                held[worst[0]] = worst[1]
                continue
            if looked_again:
                break
            looked_again = True
            unseen = [name for name in held if held[name].startswith(INSENSITIVE)]
            now = self._insensitive(unseen, {**start, **fitted})
            released = [name for name in unseen if name not in now]
            if not released:
                break
            for name in released:
                del held[name]
            start = {**start, **{name: fitted[name] for name in active}}
        coefficients = []
        for name in names:
            parameter = self._parameter(name)
            if name in held:
                coefficients.append(Coefficient(name, parameter.nominal, parameter.nominal,
                                                None, True, held[name]))
                continue
            active = [n for n in names if n not in held]
            std_error = float(errors.std_error[active.index(name)]) if errors else None
            coefficients.append(Coefficient(name, parameter.nominal, fitted[name], std_error,
                                            False))
            if name == 'material.rolling_friction' and fitted[name] >= parameter.upper - 1e-9:
                warnings.append(f'{name} reached the friction ({parameter.upper:g}): the '
                                'material does not roll (any value at or above it fits alike)')
        return MaterialFit(coefficients, self.rms(initial), self.rms(fitted), converged, message,
                           warnings)

    def _insensitive(self, names: list[str], values: Mapping[str, float]) -> dict[str, str]:
        """Return the coefficients among ``names`` the data do not depend on at ``values``."""
        if not names:
            return {}
        count = len(self._residuals(values))
        # every coefficient at its value here (the residuals take the others' starts)
        every = [parameter.name for parameter in self.parameters]
        sensitivity = self.jacobian([values[name] for name in every], every)
        found = {}
        for name in names:
            index = every.index(name)
            parameter = self._parameter(name)
            moved = (np.linalg.norm(sensitivity[:, index]) * 0.1
                     * (parameter.upper - parameter.lower) / math.sqrt(max(count, 1)))
            if moved < 0.1:
                found[name] = (f'{INSENSITIVE}: a tenth of its range moves them by '
                               f'{moved:.2g} of their noise, under a tenth')
        return found

    def _grid_start(self, active: list[str], start: Mapping[str, float]) -> np.ndarray:
        """Return the best point of a coarse grid over ``active`` (GRID_VALUES) and the start."""
        axes = []
        for name in active:
            parameter = self._parameter(name)
            values = np.linspace(parameter.lower, parameter.upper, GRID_VALUES)
            axes.append(np.unique(np.append(values, start[name])))
        grid = np.stack(np.meshgrid(*axes, indexing='ij'), axis=-1).reshape(-1, len(active))
        costs = [float(np.sum(self.residuals(point, active) ** 2)) for point in grid]
        return grid[int(np.argmin(costs))]

    def _profile_errors(self, values: np.ndarray, active: list[str], variance: float,
                        curvature_errors: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Return each coefficient's standard error from the residuals' profile; a better point.

        The cost (the sum of squared residuals) is scanned across half the coefficient's range
        either side (PROFILE_STEPS), and again across PROFILE_NEAR of the Jacobian's standard
        errors (``curvature_errors``) either side, the others held; the error is half the
        width of the region where it stays within the residual variance of the fitted cost,
        which a rough cost (bouncing) does not shrink to a parabola's curvature at one point.
        The better point is the scans' lowest where it is below the fitted cost by more than a
        hundredth of the variance (None: the fit is the lowest the scans saw).
        """
        base = float(np.sum(self.residuals(values, active) ** 2))
        best, best_cost = None, base - 0.01 * variance
        errors = np.zeros(len(active))
        for index, name in enumerate(active):
            parameter = self._parameter(name)
            span = parameter.upper - parameter.lower
            near = min(PROFILE_SHARE * span, PROFILE_NEAR * float(curvature_errors[index]))
            inside = [0.0]
            steps = np.concatenate([np.linspace(-PROFILE_SHARE * span, PROFILE_SHARE * span,
                                                PROFILE_STEPS),
                                    np.linspace(-near, near, PROFILE_STEPS)])
            for step in steps:
                moved = np.array(values, dtype=np.float64)
                moved[index] = min(max(moved[index] + step, parameter.lower), parameter.upper)
                cost = float(np.sum(self.residuals(moved, active) ** 2))
                if cost - base <= variance:
                    inside.append(moved[index] - values[index])
                if cost < best_cost:
                    best, best_cost = moved, cost
            errors[index] = 0.5 * (max(inside) - min(inside))
        return errors, best

    def _undetermined(self, active: list[str], errors) -> tuple[str, str] | None:
        """Return the coefficient to hold and why, or None when every one is determined."""
        if errors.blind is not None:
            index = int(np.argmax(np.abs(errors.blind)))
            return active[index], 'the data cannot tell it from ' + ', '.join(
                name for i, name in enumerate(active) if i != index and abs(errors.blind[i]) > 0.1)
        for first in range(len(active)):
            for second in range(first + 1, len(active)):
                if abs(errors.correlations[first, second]) > INSEPARABLE:
                    index = first if errors.std_error[first] >= errors.std_error[second] \
                        else second
                    other = active[second if index == first else first]
                    return active[index], f'the data cannot tell it from {other}'
        spans = [errors.std_error[i] / (self._parameter(name).upper
                                        - self._parameter(name).lower)
                 for i, name in enumerate(active)]
        index = int(np.argmax(spans))
        if spans[index] > 0.25:
            return active[index], (f'its standard error ({errors.std_error[index]:.2g}) would '
                                   'put half its range within one error either side')
        return None


def synthetic_sieve_analysis(model: MaterialModel, points: Sequence[tuple[float, float]],
                             duration_s: float = 600.0, noise: float = SIEVE_NOISE,
                             speed_noise: float | None = None, seed: int = 0) -> dict:
    """Return a sieve file's contents that ``model``'s material would give, with noise.

    ``points``: (crank frequency [Hz], feed rate [kg/s]) per run. Each product's mass of each
    class gets a normal scatter of ``noise`` times the class's feed; with ``speed_noise`` (a
    share), each run also has each tray's bed speed, scattered so. For planning runs (would
    they determine the coefficients?) and for checking the fit on a known material.
    """
    rng = np.random.default_rng(seed)
    frequencies = np.array([point[0] for point in points], dtype=np.float64)
    feeds = np.array([point[1] for point in points], dtype=np.float64)
    conveying, flow = model.steady_conveying(frequencies, feeds)
    fractions = model.material.mass_fractions
    runs = []
    for index, (frequency, feed) in enumerate(points):
        fed = feed * duration_s * fractions
        products = {}
        for tray in CASCADE:
            mass = flow.product(tray)[index] * duration_s + noise * fed * rng.standard_normal(
                len(fed))
            products[tray] = [float(value) for value in np.maximum(mass, 0.0)]
        run: dict = {'frequency_hz': float(frequency), 'feed_rate_kg_s': float(feed),
                     'duration_s': float(duration_s), 'products_kg': products}
        if speed_noise is not None:
            run['bed_speed_m_s'] = {
                tray: float(conveying[tray].speed[index] * (1.0 + speed_noise
                                                            * rng.standard_normal()))
                for tray in CASCADE}
        runs.append(run)
    return {'sizes_m': [float(size) for size in model.material.sizes], 'noise': noise,
            'runs': runs}
