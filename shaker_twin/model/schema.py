# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Parameter schemas: one place for each parameter's name, default, unit, range and meaning.

The nodes declare their parameters from these, ``config/shaker_twin.yaml`` holds the same
defaults, and the tables of docs/ list them; tests keep the three equal.
"""

from dataclasses import dataclass
import math
from typing import Any, Iterable, Mapping


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: name, default, unit, meaning, allowed range, and whether it may change.

    ``read_only`` parameters are read once at start-up; the others may be set at run time.
    """

    name: str
    default: Any
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    read_only: bool = True
    #: The only values allowed, where they are few (``crank.direction``: 1 or -1).
    choices: tuple | None = None

    def accept(self, value: Any) -> Any:
        """Return ``value`` as this parameter takes it, or raise ValueError saying why not.

        An int given for a float parameter becomes a float; a list for an array parameter
        becomes a tuple of floats.
        """
        if isinstance(self.default, float) and isinstance(value, int) \
                and not isinstance(value, bool):
            value = float(value)
        if self.is_array and _is_sequence(value):
            value = tuple(float(item) if isinstance(item, int) and not isinstance(item, bool)
                          else item for item in value)
        problem = self.check(value)
        if problem:
            raise ValueError(problem)
        return value

    @property
    def is_array(self) -> bool:
        """Return whether this is a double-array parameter (its default is a tuple)."""
        return isinstance(self.default, tuple)

    def check(self, value: Any) -> str | None:
        """Return why ``value`` is not acceptable, or None when it is."""
        if self.is_array:
            return self._check_array(value)
        if isinstance(self.default, str):
            if not isinstance(value, str):
                return f'{self.name} must be a string'
            if self.choices is not None and value not in self.choices:
                return f'{self.name} must be one of {", ".join(self.choices)}, got {value!r}'
            return None
        if isinstance(self.default, bool):
            return None if isinstance(value, bool) else f'{self.name} must be true or false'
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{self.name} must be a number{f" in {self.unit}" if self.unit else ""}, ' \
                f'got {value!r}'
        if math.isnan(value):
            return f'{self.name} must be a number, got NaN'
        if self.choices is not None and value not in self.choices:
            return f'{self.name} must be {" or ".join(f"{c:g}" for c in self.choices)}, ' \
                f'got {value:g}'
        if self.minimum is not None and value < self.minimum:
            return f'{self.name} = {value:g} is below the minimum of {self.minimum:g} {self.unit}'
        if self.maximum is not None and value > self.maximum:
            return f'{self.name} = {value:g} is above the maximum of {self.maximum:g} {self.unit}'
        return None

    def _check_array(self, value: Any) -> str | None:
        if not _is_sequence(value) or not len(value):
            return f'{self.name} must be a non-empty list of numbers' \
                f'{f" in {self.unit}" if self.unit else ""}'
        for index, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, (int, float)) \
                    or not math.isfinite(item):
                return f'{self.name}[{index}] must be a number, got {item!r}'
            if self.minimum is not None and item < self.minimum:
                return f'{self.name}[{index}] = {item:g} is below the minimum of ' \
                    f'{self.minimum:g} {self.unit}'.rstrip()
            if self.maximum is not None and item > self.maximum:
                return f'{self.name}[{index}] = {item:g} is above the maximum of ' \
                    f'{self.maximum:g} {self.unit}'.rstrip()
        return None


def _is_sequence(value: Any) -> bool:
    # rclpy hands a double array over as array.array('d'), a params file as a list
    return isinstance(value, (list, tuple)) or type(value).__name__ == 'array'


def values_from(specs: Iterable[ParameterSpec], parameters: Mapping[str, Any]) -> dict:
    """Return each spec's value from ``parameters`` (default when absent), checked.

    Raises ValueError naming the first parameter whose value is not acceptable.
    """
    return {spec.name: spec.accept(parameters.get(spec.name, spec.default)) for spec in specs}
