# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Declaring a node's parameters from the model's schemas, and checking changes to them."""

import math
from typing import Any, Iterable

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from shaker_twin.model.schema import ParameterSpec


class ParameterError(ValueError):
    """A parameter given at start-up that the node cannot use; the message names it.

    ``parameter`` is its name.
    """

    def __init__(self, message: str, parameter: str = ''):
        super().__init__(message)
        self.parameter = parameter


def declare(node: Node, specs: Iterable[ParameterSpec]) -> dict[str, Any]:
    """Declare every spec on ``node`` and return the values it starts with, checked.

    Raises :class:`ParameterError` naming the parameter when a start-up value is unusable.
    """
    values = {}
    for spec in specs:
        descriptor = ParameterDescriptor(
            description=f'{spec.description}' + (f' [{spec.unit}]' if spec.unit else ''),
            read_only=spec.read_only)
        if spec.minimum is not None and spec.maximum is not None \
                and math.isfinite(spec.minimum) and math.isfinite(spec.maximum):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.minimum), to_value=float(spec.maximum))]
        try:
            value = node.declare_parameter(spec.name, spec.default, descriptor).value
        except Exception as error:  # noqa: B902 - rclpy raises several types for a bad override
            raise ParameterError(f'parameter {spec.name}: {error}', spec.name) from None
        try:
            values[spec.name] = spec.accept(value)
        except ValueError as error:
            raise ParameterError(str(error), spec.name) from None
    return values


def checker(specs: Iterable[ParameterSpec]):
    """Return an on-set-parameters callback that refuses values the schema does not allow."""
    by_name = {spec.name: spec for spec in specs}

    def check(parameters) -> SetParametersResult:
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            if spec is None:
                continue
            problem = spec.check(parameter.value)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)
    return check
