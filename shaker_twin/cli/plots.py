# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""PNG figures for ``validate --plots``, in the manner of the paper's Figs. 3 and 4.

``motion.png``: displacement about the mean, velocity and acceleration of the three hinges over
the last half second of the recording; ``trajectories.png``: each hinge's path in the x-z
plane; ``measured_<tray>.png``: the model's and the accelerometer's acceleration, overlaid.
Drawn with matplotlib (the ``plots`` extra), without a display.
"""

from pathlib import Path

import numpy as np

from shaker_twin.bags.errors import BagError
from shaker_twin.model.geometry import TRAY_HINGES, TRAYS

WINDOW_S = 0.5


def _pyplot():
    try:
        import matplotlib
        matplotlib.use('Agg')
        from matplotlib import pyplot
    except ImportError:
        raise BagError('--plots needs matplotlib: pip install matplotlib (the plots '
                       'extra)') from None
    return pyplot


def write_plots(folder: str | Path, seconds: np.ndarray, motion, measured: dict) -> list[Path]:
    """Write the figures into ``folder``; return their paths.

    ``seconds`` are the crank samples' times [s]; ``motion`` maps a tray to the model's
    (position, velocity, acceleration), each (N, 2), at them;
    ``measured`` maps a tray to (times [s], model acceleration (N, 2), measured (N, 3)).
    """
    pyplot = _pyplot()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    last = seconds >= seconds[-1] - WINDOW_S
    written = []
    figure, axes = pyplot.subplots(3, 2, figsize=(11, 8), sharex=True)
    for tray in TRAYS:
        position, velocity, acceleration = motion[tray]
        label = f'{TRAY_HINGES[tray]} ({tray})'
        centred = position - position[last].mean(axis=0)
        for column, axis_name in enumerate('xz'):
            axes[0, column].plot(seconds[last], 1e3 * centred[last, column], label=label)
            axes[1, column].plot(seconds[last], velocity[last, column], label=label)
            axes[2, column].plot(seconds[last], acceleration[last, column], label=label)
    for column, axis_name in enumerate('xz'):
        axes[0, column].set_ylabel(f'{axis_name} about mean [mm]')
        axes[1, column].set_ylabel(f'v{axis_name} [m/s]')
        axes[2, column].set_ylabel(f'a{axis_name} [m/s²]')
        axes[2, column].set_xlabel('time [s]')
    for axis in axes.flat:
        axis.grid(True, alpha=0.3)
    axes[0, 0].legend(loc='upper right', fontsize=8)
    figure.suptitle('Model from the recorded crank: displacement, velocity, acceleration')
    figure.tight_layout()
    written.append(folder / 'motion.png')
    figure.savefig(written[-1], dpi=110)
    pyplot.close(figure)

    figure, axes = pyplot.subplots(1, 3, figsize=(12, 4))
    for axis, tray in zip(axes, TRAYS):
        position = 1e3 * motion[tray][0][last]
        axis.plot(position[:, 0], position[:, 1])
        axis.set_title(f'hinge {TRAY_HINGES[tray]} ({tray})')
        axis.set_xlabel('x [mm]')
        axis.set_ylabel('z [mm]')
        axis.set_aspect('equal', adjustable='datalim')
        axis.grid(True, alpha=0.3)
    figure.tight_layout()
    written.append(folder / 'trajectories.png')
    figure.savefig(written[-1], dpi=110)
    pyplot.close(figure)

    for tray, (times, model, sensed) in measured.items():
        window = times >= times[-1] - WINDOW_S
        figure, axes = pyplot.subplots(2, 1, figsize=(9, 6), sharex=True)
        for axis, (model_column, sensed_column, name) in zip(axes, ((0, 0, 'x'), (1, 2, 'z'))):
            axis.plot(times[window], sensed[window, sensed_column], '.', markersize=2,
                      label='measured')
            axis.plot(times[window], model[window, model_column], label='model')
            axis.set_ylabel(f'a{name} [m/s²]')
            axis.grid(True, alpha=0.3)
        axes[0].legend(loc='upper right')
        axes[1].set_xlabel('time [s]')
        figure.suptitle(f'{tray} tray: accelerometer against the model')
        figure.tight_layout()
        written.append(folder / f'measured_{tray}.png')
        figure.savefig(written[-1], dpi=110)
        pyplot.close(figure)
    return written
