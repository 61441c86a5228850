# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What every command shares: turning user mistakes into one line and exit code 2."""

import os
from pathlib import Path
import signal
import sys
import threading
from typing import Callable, Sequence

from shaker_twin.bags.errors import BagError
from shaker_twin.model.conveying import CONVEYING_PARAMETERS
from shaker_twin.model.dynamics import DriveModel, DynamicsError, MassModel
from shaker_twin.model.errors import GeometryError, ModelError
from shaker_twin.model.geometry import Geometry, TRAY_PARAMETERS, TRAYS
from shaker_twin.model.kinematics import Linkage
from shaker_twin.model.limits import (bands_from_parameters, drive_bands_from_parameters,
                                      LIMIT_PARAMETERS)
from shaker_twin.model.schema import values_from
from shaker_twin.model.sweep import SweepModel
from shaker_twin.params_file import check_parameters_file, default_params_file, ParamsFileError

#: Exit codes of every command: 0 success, 1 a check failed, 2 unusable input.
EXIT_OK, EXIT_CHECK_FAILED, EXIT_USAGE = 0, 1, 2


class CommandError(ValueError):
    """A command line that cannot be carried out; the message says what to change."""


#: The errors that mean the user gave something wrong; anything else is a bug and keeps its
#: traceback.
USER_ERRORS = (ModelError, ParamsFileError, BagError, CommandError)


def user_error_line(prog: str, error: Exception) -> str:
    """Return ``prog: error: ...`` on one line, whatever line breaks the error's text has."""
    return f'{prog}: error: {" ".join(str(error).split())}'


def run_command(prog: str, body: Callable[[Sequence[str] | None], int],
                argv: Sequence[str] | None) -> int:
    """Run ``body(argv)``; a user error becomes ``prog: error: ...`` on stderr and exit 2."""
    try:
        return body(argv)
    except USER_ERRORS as error:
        print(user_error_line(prog, error), file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        # Output piped into head and closed: not an error of ours; keep Python quiet at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as error:
        # a file or folder the user named cannot be read or written
        where = f': {error.filename}' if error.filename else ''
        print(f'{prog}: error: {error.strerror or error}{where}', file=sys.stderr)
        return EXIT_USAGE


def resolve_params_file(path: str | os.PathLike | None) -> Path:
    """Return ``path`` as a Path, or the package's own config/shaker_twin.yaml when not given."""
    return Path(path) if path else default_params_file()


def linkage_from_params_file(path: str | os.PathLike | None,
                             node: str = 'kinematics') -> Linkage:
    """Return the checked linkage ``node`` would get from ``path`` (default: the package's).

    A geometry error keeps the parameters it names and gains the file's path.
    """
    path = resolve_params_file(path)
    return _linkage(path, check_parameters_file(path, node))


def _linkage(path: Path, parameters: dict) -> Linkage:
    """Return the checked linkage of the file's ``parameters``; errors gain the file's path."""
    try:
        return Linkage(Geometry.from_parameters(
            {k: v for k, v in parameters.items() if k.startswith('geometry.')}))
    except GeometryError as error:
        raise GeometryError(f'{path}: {error}', error.parameters) from None


def drive_from_params_file(path: str | os.PathLike | None) -> DriveModel:
    """Return the drive model (geometry and masses) of ``path`` (default: the package's).

    Raises an error naming the file and the parameter when a value cannot be used.
    """
    path = resolve_params_file(path)
    return _drive(path, check_parameters_file(path, 'kinematics'))


def _drive(path: Path, parameters: dict) -> DriveModel:
    """Return the drive model of the file's kinematics ``parameters``; errors gain the path."""
    linkage = _linkage(path, parameters)
    try:
        return DriveModel(linkage, MassModel.from_parameters(parameters))
    except DynamicsError as error:
        raise DynamicsError(f'{path}: {error}') from None


def sweep_model(params_file, friction: float | None = None) -> SweepModel:
    """Return the sweep model the parameters file describes (default: the package's).

    Raises an error naming the file and the parameter when a value cannot be used.
    """
    path = resolve_params_file(params_file)
    machine = check_parameters_file(path, 'kinematics')
    drive = _drive(path, machine)
    try:
        values = values_from((*TRAY_PARAMETERS, *CONVEYING_PARAMETERS), machine)
        limits = values_from((*TRAY_PARAMETERS, *LIMIT_PARAMETERS),
                             check_parameters_file(path, 'monitor'))
        if friction is not None:
            values['conveying.friction'] = CONVEYING_PARAMETERS[0].accept(friction)
    except ValueError as error:
        raise ParamsFileError(f'{path}: {error}') from None
    drive_bands, _ = drive_bands_from_parameters(limits)
    return SweepModel(drive,
                      {tray: values[f'trays.{tray}.deck_angle'] for tray in TRAYS},
                      values['conveying.friction'], bands_from_parameters(limits), drive_bands)


class StopRequest:
    """Set by Ctrl-C (SIGINT) or SIGTERM, for the commands that run until they are stopped.

    Creating one installs the handlers (replacing rclpy's, which these commands turn off so
    that they can finish their work, such as closing a bag, before rclpy shuts down).
    """

    def __init__(self):
        self.event = threading.Event()
        #: The name of the first signal received (``SIGINT``, ``SIGTERM``), or None.
        self.signal_name: str | None = None
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)

    def _on_signal(self, number, _frame) -> None:
        self.signal_name = self.signal_name or signal.Signals(number).name
        self.event.set()

    def is_set(self) -> bool:
        """Return whether a stop was asked for."""
        return self.event.is_set()

    def set(self) -> None:
        """Ask for a stop from the program itself (end of --duration, a node died)."""
        self.event.set()

    def wait(self, seconds: float) -> bool:
        """Wait up to ``seconds`` for a stop; return whether one was asked for."""
        return self.event.wait(seconds)
