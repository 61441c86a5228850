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

        An int given for a float parameter becomes a float.
        """
        if isinstance(self.default, float) and isinstance(value, int) \
                and not isinstance(value, bool):
            value = float(value)
        problem = self.check(value)
        if problem:
            raise ValueError(problem)
        return value

    def check(self, value: Any) -> str | None:
        """Return why ``value`` is not acceptable, or None when it is."""
        if isinstance(self.default, str):
            return None if isinstance(value, str) else f'{self.name} must be a string'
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


def values_from(specs: Iterable[ParameterSpec], parameters: Mapping[str, Any]) -> dict:
    """Return each spec's value from ``parameters`` (default when absent), checked.

    Raises ValueError naming the first parameter whose value is not acceptable.
    """
    return {spec.name: spec.accept(parameters.get(spec.name, spec.default)) for spec in specs}
