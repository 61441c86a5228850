# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A deck's cells, compiled: each cell's passage rates, and the steady cascade along the deck.

:class:`~shaker_twin.model.material.flow.MaterialFlow` documents the model and prepares what
these take. Each cell's rates depend on what it holds (the bed's depth, its layer, the
particles lodged in the openings), so the steady cascade solves a small fixed point in every
cell, one after the other along the deck: a loop of loops that numpy could only run as dozens
of calls per cell (about 40 ms a prediction), compiled it is a fraction of a millisecond.
Numba compiles it once and caches it on disk.
"""

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _bed(mass: np.ndarray, sizes: np.ndarray, per_depth: float) -> tuple[float, float]:
    """Return a cell's bed depth [m] and layer (its mass-mean size) [m]."""
    total = 0.0
    weighted = 0.0
    for index in range(len(mass)):
        total += mass[index]
        weighted += mass[index] * sizes[index]
    depth = total * per_depth
    layer = weighted / total if total > 0.0 else sizes[0]
    return depth, layer


@numba.njit(cache=True)
def _shares(mass: np.ndarray, sizes: np.ndarray, per_depth: float, blinds: np.ndarray,
            blinding: bool, stratification: float, out: np.ndarray) -> tuple[float, float]:
    """Write each class's share at the screen and open into ``out``; return depth and layer.

    At the screen is a layer's worth of the bed: mixed, every class's ``lambda / H``; fully
    stratified, the finest classes fill it first (a class sits at the screen for the part of
    it that lies within a layer of the deck). ``stratification`` weighs the two. The lodging
    particles at the screen take open area, ``exp(-covered)``.
    """
    depth, layer = _bed(mass, sizes, per_depth)
    crowding = min(1.0, layer / max(depth, 1e-300))
    below = 0.0
    covered = 0.0
    for index in range(len(mass)):
        share = crowding
        if stratification > 0.0:
            height = mass[index] * per_depth
            if height > 0.0:
                sorted_share = min(1.0, max(0.0, (layer - below) / height))
            else:
                sorted_share = 1.0 if below < layer else 0.0
            below += height
            share = (1.0 - stratification) * crowding + stratification * sorted_share
        out[index] = share
        covered += share * mass[index] * blinds[index]
    if blinding:
        open_share = math.exp(-covered)
        for index in range(len(mass)):
            out[index] *= open_share
    return depth, layer


@numba.njit(cache=True)
def _rates(mass: np.ndarray, constants: np.ndarray, sizes: np.ndarray, per_depth: float,
           blinds: np.ndarray, blinding: bool, stratification: float, percolation: float,
           out: np.ndarray) -> None:
    """Write a cell's passage rate of each class [1/s] into ``out``."""
    depth, layer = _shares(mass, sizes, per_depth, blinds, blinding, stratification, out)
    above = max(depth / max(layer, 1e-300) - 1.0, 0.0) if percolation > 0.0 else 0.0
    for index in range(len(mass)):
        rate = out[index] * constants[index]
        if above > 0.0:
            rate /= 1.0 + rate * percolation * above / max(layer, 1e-300) * sizes[index]
        out[index] = rate


@numba.njit(cache=True)
def cell_shares(mass: np.ndarray, sizes: np.ndarray, per_depth: float, blinds: np.ndarray,
                blinding: bool, stratification: float) -> np.ndarray:
    """Return each cell's share of each class at the screen and open (cells, C)."""
    shares = np.empty_like(mass)
    for cell in range(mass.shape[0]):
        _shares(mass[cell], sizes, per_depth, blinds, blinding, stratification, shares[cell])
    return shares


@numba.njit(cache=True)
def cell_rates(mass: np.ndarray, constants: np.ndarray, sizes: np.ndarray, per_depth: float,
               blinds: np.ndarray, blinding: bool, stratification: float,
               percolation: float) -> np.ndarray:
    """Return each cell's passage rate of each class (cells, C); ``constants`` (cells, C)."""
    rates = np.empty_like(mass)
    for cell in range(mass.shape[0]):
        _rates(mass[cell], constants[cell], sizes, per_depth, blinds, blinding, stratification,
               percolation, rates[cell])
    return rates


@numba.njit(cache=True)
def steady_deck(source: np.ndarray, cell_time: np.ndarray, constants: np.ndarray,
                sizes: np.ndarray, per_depth: float, blinds: np.ndarray, blinding: bool,
                stratification: float, percolation: float, rounds: int):
    """Return one deck's steady cascade per point (MaterialFlow.steady's loop over cells).

    ``source`` (P, cells, C) is what lands on each cell [kg/s], ``cell_time`` (P,) the time a
    cell holds the bed, ``constants`` (P, C) the k_i at the screen. Returns what passes each
    cell (P, cells, C), what leaves over the end (P, C), and per point the sum of the cells'
    depths, the deepest cell's depth and its layer.
    """
    points, cells, classes = source.shape
    passed = np.zeros((points, cells, classes))
    leaving = np.zeros((points, classes))
    depth_sum = np.zeros(points)
    peak = np.zeros(points)
    peak_layer = np.full(points, sizes[0])
    inflow = np.empty(classes)
    outflow = np.empty(classes)
    held = np.empty(classes)
    rates = np.empty(classes)
    for point in range(points):
        hold = cell_time[point]
        flowing = np.zeros(classes)
        for cell in range(cells):
            for index in range(classes):
                inflow[index] = flowing[index] + source[point, cell, index]
                held[index] = inflow[index] * hold
                outflow[index] = inflow[index] / (1.0 + constants[point, index] * hold)
            depth, layer = _bed(held, sizes, per_depth)
            # a bed no deeper than a layer as it enters stays so (what leaves only thins it,
            # and takes the fines first): separated screening, exactly; only a crowded cell,
            # or one whose openings blind, needs the fixed point: what passes depends on
            # what stays
            if blinding or depth > layer:
                for _ in range(rounds):
                    for index in range(classes):
                        held[index] = outflow[index] * hold
                    _rates(held, constants[point], sizes, per_depth, blinds, blinding,
                           stratification, percolation, rates)
                    for index in range(classes):
                        outflow[index] = inflow[index] / (1.0 + rates[index] * hold)
            for index in range(classes):
                held[index] = outflow[index] * hold
            depth, layer = _bed(held, sizes, per_depth)
            if depth > peak[point]:
                peak[point], peak_layer[point] = depth, layer
            depth_sum[point] += depth
            for index in range(classes):
                passed[point, cell, index] = inflow[index] - outflow[index]
                flowing[index] = outflow[index]
        leaving[point] = flowing
    return passed, leaving, depth_sum, peak, peak_layer
