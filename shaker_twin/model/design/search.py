# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A design problem and its solution: free parameters, targets or an objective, constraints.

The problem is scored on the unit box of its free parameters. Every candidate gets one
number, lower is better, with a feasible candidate always ahead of an infeasible one:

- a candidate that cannot be built (a geometry that does not assemble over a full turn) or
  that breaks a constraint scores ``INFEASIBLE * (1 + violation)``, the violation being the
  sum of each constraint's excess relative to its bound (a figure without a value, NaN,
  counts as a violation of 1; an unbuilt machine as :data:`UNBUILT`);
- otherwise the score is the sum of the squared relative errors of the targets, or the
  objective (negated to maximize).

It is searched with scipy's differential evolution (:func:`scipy.optimize.
differential_evolution`), vectorised: each generation is one batch through
:func:`~shaker_twin.model.design.figures.evaluate`, so a material figure costs one point-mass
run a generation. Its initial population is a scrambled Sobol sample. Where every figure is
of the motion or the drive (smooth and cheap), the best candidates are then polished with a
bounded Nelder-Mead from each; where a material figure is involved, the search ends with a
batched local refinement around the best (finer and finer grids, each one batch), since the point
mass is not smooth enough for a gradient and costs the same for one candidate as for a
hundred. docs/design.md says what this guarantees and what not.
"""

from dataclasses import dataclass, field
import math
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc

from shaker_twin.model.design.figures import evaluate, Evaluation, FIGURES, MachineCache
from shaker_twin.model.errors import ModelError

#: The score of an infeasible candidate is this times (1 + its violation).
INFEASIBLE = 1e9
#: The violation of a candidate whose machine cannot be built.
UNBUILT = 1e3
#: A target is met when its relative error is at most this (the goal: 0.1 %).
TARGET_TOLERANCE = 1e-3
#: A constraint binds when its figure is within this share of its bound.
BINDING_SHARE = 5e-3
#: Differential evolution on motion and drive figures (a candidate costs about 3 ms): at
#: least this many candidates a generation (a power of 2, 8 per free parameter), and
#: generations at most.
POPULATION, GENERATIONS = 32, 40
#: The same with a material figure: a generation is one point-mass run, which costs about as
#: much for one candidate as for a hundred (0.4 s against 0.9 s here), so few, wide
#: generations.
MATERIAL_POPULATION, MATERIAL_GENERATIONS = 64, 2
#: The batched refinement: grid points per free parameter (by how many are free; 5 beyond),
#: each round one batch around the best so far, its half-width the last round's spacing. A
#: batch costs about the same up to a few hundred candidates, so few rounds of fine grids.
REFINE_POINTS = {1: 33, 2: 15, 3: 7}
#: Starts of the Nelder-Mead polish (the best distinct candidates found).
POLISH_STARTS = 3


#: Parameters that must stay above zero (the schema's minimum is 0 or none): the crank's
#: frequency and the linkage's lengths (l_bc may be 0, its coincident hinges).
_LENGTHS = ('oa', 'ab', 'cf', 'bb1', 'kf', 'lq')
POSITIVE = frozenset({'frequency_hz', *(f'geometry.l_{name}' for name in _LENGTHS)})


class DesignError(ModelError):
    """A problem that cannot be posed: its message names the parameter, figure or bound."""


@dataclass(frozen=True)
class FreeParameter:
    """A parameter the design may change, within [low, high]."""

    name: str
    low: float
    high: float


@dataclass(frozen=True)
class Constraint:
    """``figure <= bound`` (``at_most``) or ``figure >= bound``."""

    figure: str
    bound: float
    at_most: bool

    def __str__(self) -> str:
        """Return it as the command line gives it (``figure <= bound``)."""
        return f'{self.figure} {"<=" if self.at_most else ">="} {self.bound:g}'

    def excess(self, values: np.ndarray) -> np.ndarray:
        """Return how far beyond the bound each value is, relative to it (0 within; NaN: 1)."""
        scale = max(abs(self.bound), 1e-12)
        beyond = (values - self.bound) if self.at_most else (self.bound - values)
        return np.where(np.isnan(values), 1.0, np.maximum(beyond, 0.0) / scale)

    def binds(self, value: float) -> bool:
        """Return whether ``value`` sits at the bound (within :data:`BINDING_SHARE`)."""
        return abs(value - self.bound) <= BINDING_SHARE * max(abs(self.bound), 1e-12)


@dataclass
class DesignProblem:
    """What to find: the machine ``base`` with ``free`` parameters changed.

    So that the ``targets`` (figure -> value) are met, or ``objective`` (figure) is maximized
    (``maximize``) or minimized, with every constraint holding.
    """

    base: dict[str, Any]
    free: list[FreeParameter]
    targets: dict[str, float] = field(default_factory=dict)
    objective: str | None = None
    maximize: bool = True
    constraints: list[Constraint] = field(default_factory=list)
    tolerance: float = TARGET_TOLERANCE

    def __post_init__(self):
        """Refuse a problem that cannot be posed (:func:`check_problem`)."""
        check_problem(self)

    @property
    def figures(self) -> list[str]:
        """Return every figure the problem reads."""
        names = [*self.targets, *([self.objective] if self.objective else []),
                 *(constraint.figure for constraint in self.constraints)]
        return list(dict.fromkeys(names))

    @property
    def cheap(self) -> bool:
        """Return whether every figure is of the motion or the drive (no point mass)."""
        return all(FIGURES[name].needs != 'material' for name in self.figures)

    def values(self, unit: np.ndarray) -> np.ndarray:
        """Return the free parameters at points of the unit box (both N, k)."""
        low = np.array([free.low for free in self.free])
        high = np.array([free.high for free in self.free])
        return low + np.clip(unit, 0.0, 1.0) * (high - low)

    def changes(self, free_values: Sequence[float]) -> dict[str, float]:
        """Return every parameter a point changes: the free ones and those tied to them."""
        changed = {free.name: float(value) for free, value in zip(self.free, free_values)}
        return {**changed, **tied_parameters({**self.base, **changed}, set(changed))}

    def candidates(self, unit: np.ndarray) -> list[dict[str, Any]]:
        """Return the machines at points of the unit box (N, k)."""
        return [{**self.base, **self.changes(row)} for row in self.values(np.atleast_2d(unit))]


#: Geometry parameters that follow others: eqs. (6)-(7) hold the lower tray's guide rigid only
#: with B's virtual pivot B1 at F + (l_bc, 0) and l_bb1 = l_cf (check_assembly refuses any
#: other), so freeing one side moves the other with it. (dependent, its value from the machine)
TIED: tuple[tuple[str, tuple[str, ...], Callable[[Mapping[str, Any]], float]], ...] = (
    ('geometry.l_bb1', ('geometry.l_cf',), lambda p: p['geometry.l_cf']),
    ('geometry.x_b1', ('geometry.x_f', 'geometry.l_bc'),
     lambda p: p['geometry.x_f'] + p['geometry.l_bc']),
    ('geometry.y_b1', ('geometry.y_f',), lambda p: p['geometry.y_f']),
)


def tied_parameters(machine: Mapping[str, Any], free: set[str]) -> dict[str, float]:
    """Return the values of the parameters tied to the ``free`` ones (:data:`TIED`)."""
    return {dependent: float(rule(machine)) for dependent, sources, rule in TIED
            if free & set(sources) and dependent not in free}


def check_problem(problem: DesignProblem) -> None:
    """Raise DesignError naming what cannot be posed (figures, bounds, contradictions)."""
    if not problem.free:
        raise DesignError('nothing is free: give at least one --free NAME=LOW:HIGH')
    if bool(problem.targets) == bool(problem.objective):
        raise DesignError('give targets or one objective (to maximize or minimize), not both')
    for name in problem.figures:
        if name not in FIGURES:
            raise DesignError(f'unknown figure {name!r}; known: ' + ', '.join(FIGURES))
    for free in problem.free:
        if not (math.isfinite(free.low) and math.isfinite(free.high)):
            raise DesignError(f'{free.name}: bounds must be numbers, got {free.low}:{free.high}')
        if free.low >= free.high:
            raise DesignError(f'{free.name}: the lower bound {free.low:g} is not below the '
                              f'upper {free.high:g}')
    for name, value in problem.targets.items():
        if not math.isfinite(value):
            raise DesignError(f'the target of {name} must be a number, got {value}')
    for constraint in problem.constraints:
        if not math.isfinite(constraint.bound):
            raise DesignError(f"{constraint.figure}: a constraint's bound must be a number, "
                              f'got {constraint.bound}')
    for figure in {constraint.figure for constraint in problem.constraints}:
        uppers = [c.bound for c in problem.constraints if c.figure == figure and c.at_most]
        lowers = [c.bound for c in problem.constraints if c.figure == figure and not c.at_most]
        if uppers and lowers and max(lowers) > min(uppers):
            raise DesignError(f'contradictory constraints: {figure} >= {max(lowers):g} and '
                              f'<= {min(uppers):g}')
        target = problem.targets.get(figure)
        if target is not None and (any(target > bound for bound in uppers)
                                   or any(target < bound for bound in lowers)):
            raise DesignError(f'the target {figure} = {target:g} breaks its own constraint')


@dataclass
class DesignResult:
    """The best machine found, its figures, and whether it does what was asked."""

    problem: DesignProblem
    free_values: dict[str, float]
    #: Every parameter the design changes: the free ones and those tied to them.
    parameters: dict[str, float]
    figures: dict[str, float]
    feasible: bool
    reached: bool
    refused: str | None
    evaluations: int
    batches: int
    #: The constraints at their bound, and the free parameters at an end of their range.
    binding: list[str]
    #: The constraints broken (infeasible), most broken first.
    broken: list[str]

    @property
    def success(self) -> bool:
        """Return whether the design holds every constraint and meets every target."""
        return self.feasible and self.reached

    def as_dict(self) -> dict:
        """Return the result as plain Python values (JSON: NaN as None)."""
        def number(value):
            return None if value is None or not math.isfinite(value) else float(value)
        problem = self.problem
        return {
            'success': self.success, 'feasible': self.feasible, 'reached': self.reached,
            'free': {free.name: {'value': number(self.free_values[free.name]),
                                 'low': free.low, 'high': free.high} for free in problem.free},
            'parameters': self.parameters,
            'targets': {name: {'target': value, 'achieved': number(self.figures.get(name)),
                               'relative_error': number(_relative_error(
                                   self.figures.get(name, math.nan), value))}
                        for name, value in problem.targets.items()},
            'objective': None if problem.objective is None else {
                'figure': problem.objective, 'sense': 'maximize' if problem.maximize
                else 'minimize', 'achieved': number(self.figures.get(problem.objective))},
            'constraints': [{'constraint': str(c), 'achieved': number(self.figures.get(c.figure)),
                             'holds': bool(c.excess(np.array([self.figures.get(
                                 c.figure, math.nan)]))[0] == 0.0),
                             'binds': str(c) in self.binding} for c in problem.constraints],
            'binding': self.binding, 'broken': self.broken, 'refused': self.refused,
            'figures': {name: number(value) for name, value in self.figures.items()},
            'evaluations': self.evaluations, 'batches': self.batches,
        }


def _relative_error(value: float, target: float) -> float:
    return abs(value - target) / max(abs(target), 1e-12)


class Scorer:
    """Scores batches of the unit box for a problem (module doc), and keeps the best seen."""

    def __init__(self, problem: DesignProblem, cache: MachineCache | None = None):
        self.problem = problem
        self.cache = cache or MachineCache()
        self.evaluations = 0
        self.batches = 0
        self.best_score = math.inf
        self.best_unit: np.ndarray | None = None

    def evaluation(self, unit: np.ndarray) -> Evaluation:
        """Return the figures of points of the unit box (N, k)."""
        unit = np.atleast_2d(unit)
        self.evaluations += len(unit)
        self.batches += 1
        return evaluate(self.problem.candidates(unit), self.problem.figures, self.cache)

    def violation(self, found: Evaluation) -> np.ndarray:
        """Return how far each candidate breaks the constraints (module doc)."""
        count = len(next(iter(found.values.values())))
        violation = np.zeros(count)
        for constraint in self.problem.constraints:
            violation += constraint.excess(found.values[constraint.figure])
        for index in found.refused:
            violation[index] = UNBUILT
        return violation

    def scores(self, unit: np.ndarray) -> np.ndarray:
        """Return the score of each point of the unit box (N, k); lower is better."""
        unit = np.atleast_2d(unit)
        found = self.evaluation(unit)
        problem = self.problem
        violation = self.violation(found)
        if problem.targets:
            error = np.zeros(len(unit))
            for name, target in problem.targets.items():
                relative = (found.values[name] - target) / max(abs(target), 1e-12)
                error += np.where(np.isnan(relative), math.inf, relative ** 2)
            goal = error
        else:
            assert problem.objective is not None   # check_problem: targets or an objective
            value = found.values[problem.objective]
            goal = -value if problem.maximize else value
        undefined = ~np.isfinite(goal)
        violation = np.where(undefined & (violation == 0.0), 1.0, violation)
        score = np.where(violation > 0.0, INFEASIBLE * (1.0 + violation), goal)
        best = int(np.argmin(score))
        if score[best] < self.best_score:
            self.best_score, self.best_unit = float(score[best]), unit[best].copy()
        return score


def solve(problem: DesignProblem, seed: int = 0,
          progress: Callable[[str], None] | None = None) -> DesignResult:
    """Search for the design (module doc) and return the best machine found."""
    scorer = Scorer(problem)
    dimensions = len(problem.free)
    population, generations = (POPULATION, GENERATIONS) if problem.cheap else \
        (MATERIAL_POPULATION, MATERIAL_GENERATIONS)
    members = max(population, 8 * dimensions)
    initial = qmc.Sobol(dimensions, scramble=True, seed=seed).random_base2(
        math.ceil(math.log2(members)))

    def batch(unit_columns: np.ndarray) -> np.ndarray:
        # scipy's vectorised form: parameters in rows, candidates in columns
        return scorer.scores(np.asarray(unit_columns).T)

    differential_evolution(batch, [(0.0, 1.0)] * dimensions, init=initial,
                           maxiter=generations, tol=1e-8, atol=0.0, polish=False,
                           vectorized=True, updating='deferred', seed=seed,
                           mutation=(0.5, 1.0), recombination=0.7)
    if progress:
        progress(f'differential evolution: {scorer.evaluations} candidates in '
                 f'{scorer.batches} batches')
    if problem.cheap:
        _polish(scorer)
    else:
        _refine(scorer)
    return _result(problem, scorer)


def _polish(scorer: Scorer) -> None:
    """Bounded Nelder-Mead from the best candidate (cheap, smooth figures only)."""
    assert scorer.best_unit is not None
    start = scorer.best_unit
    for _ in range(POLISH_STARTS):
        result = minimize(lambda unit: float(scorer.scores(unit[None, :])[0]), start,
                          method='Nelder-Mead', bounds=[(0.0, 1.0)] * len(start),
                          options={'xatol': 1e-10, 'fatol': 1e-16, 'maxfev': 600})
        if np.allclose(result.x, start, atol=1e-9, rtol=0.0):
            break
        start = scorer.best_unit


def _refine(scorer: Scorer) -> None:
    """Grids around the best candidate, each finer than the last, each one batch (material)."""
    assert scorer.best_unit is not None
    dimensions = len(scorer.best_unit)
    points = REFINE_POINTS.get(dimensions, 5)
    # the first grid reaches the population's spacing; each next one the last one's
    half_width = 2.0 / MATERIAL_POPULATION ** (1.0 / dimensions)
    for _ in range(2 if dimensions <= 2 else 3):
        centre = scorer.best_unit
        axes = [np.linspace(max(0.0, c - half_width), min(1.0, c + half_width), points)
                for c in centre]
        grid = np.stack([axis.ravel() for axis in np.meshgrid(*axes, indexing='ij')], axis=1)
        scorer.scores(grid)
        half_width *= 2.0 / (points - 1)


def _result(problem: DesignProblem, scorer: Scorer) -> DesignResult:
    assert scorer.best_unit is not None
    unit = scorer.best_unit
    found = evaluate(problem.candidates(unit[None, :]), list(FIGURES), scorer.cache)
    figures = found.candidate(0)
    values = problem.values(unit[None, :])[0]
    violation = scorer.violation(Evaluation(
        {name: np.array([figures[name]]) for name in figures}, found.refused))[0]
    feasible = violation == 0.0 and not found.refused
    reached = feasible and all(_relative_error(figures[name], target) <= problem.tolerance
                               for name, target in problem.targets.items())
    binding = [str(c) for c in problem.constraints if c.binds(figures[c.figure])]
    span = np.array([free.high - free.low for free in problem.free])
    for free, value, width in zip(problem.free, values, span):
        lower = value - free.low < free.high - value
        if min(value - free.low, free.high - value) <= 1e-6 * width:
            binding.append(f'{free.name} at its {"lower" if lower else "upper"} bound '
                           f'{free.low if lower else free.high:g}')
    excess = [(float(c.excess(np.array([figures[c.figure]]))[0]), str(c))
              for c in problem.constraints]
    broken = [text for amount, text in sorted(excess, reverse=True) if amount > 0.0]
    return DesignResult(problem, {free.name: float(value) for free, value in
                                  zip(problem.free, values)}, problem.changes(values),
                        figures, feasible, reached, found.refused.get(0),
                        scorer.evaluations, scorer.batches, binding, broken)


@dataclass
class ParetoFront:
    """The trade-off between two figures: the non-dominated candidates of a sample."""

    figures: tuple[str, str]
    maximize: tuple[bool, bool]
    free_values: np.ndarray      # (P, k), the front's points in order of the first figure
    values: np.ndarray           # (P, 2)
    sampled: np.ndarray          # (N, 2), every feasible candidate of the sample
    evaluations: int


def pareto_front(problem: DesignProblem, figures: tuple[str, str],
                 maximize: tuple[bool, bool], samples: int = 256,
                 seed: int = 0) -> ParetoFront:
    """Return the non-dominated feasible candidates of a Sobol sample of the free box.

    ``problem`` gives the machine, free parameters and constraints (its targets and
    objective are not used: any will do). Its resolution is the sample's: docs/design.md.
    """
    for name in figures:
        if name not in FIGURES:
            raise DesignError(f'unknown figure {name!r}; known: ' + ', '.join(FIGURES))
    if samples < 8:
        raise DesignError(f'--samples must be at least 8, got {samples}')
    scorer = Scorer(problem)
    unit = qmc.Sobol(len(problem.free), scramble=True, seed=seed).random(samples)
    found = evaluate(problem.candidates(unit), list(dict.fromkeys([*figures, *problem.figures])),
                     scorer.cache)
    violation = scorer.violation(found)
    pair = np.stack([found.values[figures[0]], found.values[figures[1]]], axis=1)
    usable = (violation == 0.0) & np.all(np.isfinite(pair), axis=1)
    oriented = pair * np.where(maximize, 1.0, -1.0)   # larger is better in both columns
    front = []
    for index in np.nonzero(usable)[0]:
        better = np.all(oriented[usable] >= oriented[index], axis=1) & \
            np.any(oriented[usable] > oriented[index], axis=1)
        if not better.any():
            front.append(index)
    front_indices = np.array(sorted(front, key=lambda i: pair[i, 0]), dtype=int)
    return ParetoFront(figures, maximize, problem.values(unit)[front_indices],
                       pair[front_indices], pair[usable], samples)


def parse_constraint(text: str) -> Constraint:
    """Return the constraint ``'FIGURE<=VALUE'`` or ``'FIGURE>=VALUE'``; DesignError if not."""
    for operator, at_most in (('<=', True), ('>=', False)):
        if operator in text:
            figure, _, bound = text.partition(operator)
            return Constraint(figure.strip(), _number(bound, f'the bound of {text!r}'), at_most)
    raise DesignError(f'a constraint is FIGURE<=VALUE or FIGURE>=VALUE, got {text!r}')


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise DesignError(f'{what} must be a number, got {text.strip()!r}') from None
    if not math.isfinite(value):
        raise DesignError(f'{what} must be a finite number, got {text.strip()!r}')
    return value


def parse_assignment(text: str, what: str) -> tuple[str, str]:
    """Split ``NAME=VALUE``; DesignError naming ``what`` when it is not."""
    name, equals, value = text.partition('=')
    if not equals or not name.strip() or not value.strip():
        raise DesignError(f'{what} is NAME=VALUE, got {text!r}')
    return name.strip(), value.strip()


def parse_free(text: str, specs: Mapping[str, Any]) -> FreeParameter:
    """Return the free parameter ``NAME=LOW:HIGH``, checked against its spec in ``specs``."""
    name, bounds = parse_assignment(text, '--free')
    if name not in specs:
        raise DesignError(f'--free {name}: not a parameter that changes a design figure; '
                          'free one of: ' + ', '.join(specs))
    low_text, colon, high_text = bounds.partition(':')
    if not colon:
        raise DesignError(f'--free {name}: the range is LOW:HIGH, got {bounds!r}')
    low = _number(low_text, f'--free {name}: the lower bound')
    high = _number(high_text, f'--free {name}: the upper bound')
    if low >= high:
        raise DesignError(f'--free {name}: the lower bound {low:g} is not below the upper '
                          f'{high:g} (bounds reversed?)')
    spec = specs[name]
    if name in POSITIVE and low <= 0.0:
        raise DesignError(f'--free {name}: the range must lie above 0 {spec.unit}, got '
                          f'{low:g}:{high:g}')
    minimum = -math.inf if spec.minimum is None else spec.minimum
    maximum = math.inf if spec.maximum is None else spec.maximum
    if low < minimum or high > maximum:
        raise DesignError(f"--free {name}: {low:g}:{high:g} leaves the parameter's range "
                          f'{minimum:g} to {maximum:g} {spec.unit}'.rstrip())
    return FreeParameter(name, low, high)


def parse_target(text: str) -> tuple[str, float]:
    """Return ``(figure, value)`` of ``FIGURE=VALUE``."""
    figure, value = parse_assignment(text, '--target')
    if figure not in FIGURES:
        raise DesignError(f'--target: unknown figure {figure!r}; known: ' + ', '.join(FIGURES))
    return figure, _number(value, f'--target {figure}')


def grid(problem: DesignProblem, points: Sequence[int]) -> tuple[np.ndarray, Evaluation]:
    """Return a full grid of the free box (``points`` per parameter) and its figures."""
    axes = [np.linspace(0.0, 1.0, count) for count in points]
    unit = np.stack([axis.ravel() for axis in np.meshgrid(*axes, indexing='ij')], axis=1)
    return problem.values(unit), evaluate(problem.candidates(unit), problem.figures)
