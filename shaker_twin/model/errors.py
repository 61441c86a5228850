# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Errors raised by the pure model."""


class ModelError(ValueError):
    """Base class of every error the model raises for bad input."""


class GeometryError(ModelError):
    """A geometry that is malformed or cannot assemble.

    ``parameters`` names the contract parameters at fault (``geometry.l_ab``, ...), so that the
    caller can tell the user exactly which values to change.
    """

    def __init__(self, message: str, parameters: tuple[str, ...] = ()):
        super().__init__(message)
        self.parameters = tuple(parameters)


class CrankInputError(ModelError):
    """Crank samples that the model cannot use (wrong shapes, non-finite values)."""
