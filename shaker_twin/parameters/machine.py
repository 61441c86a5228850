# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""From a parameters file to the machine it describes: linkage, drive, crank stream, sweep.

The offline commands (validate, rig_sim, figures, sweep, bringup's report) read a parameters
file through these, as the nodes read theirs, so that both see the same machine. Each error
names the file and the parameter at fault.
"""

import os
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from shaker_twin.model.drive.loads import DriveModel, DynamicsError, MassModel
from shaker_twin.model.errors import GeometryError
from shaker_twin.model.material.properties import (decks_from_parameters, FRICTION,
                                                   material_from_parameters, MaterialError,
                                                   RESTITUTION, ROLLING_FRICTION)
from shaker_twin.model.mechanism.crank_stream import CrankStreamSettings
from shaker_twin.model.mechanism.frames import StaticFrame, twin_frames
from shaker_twin.model.mechanism.geometry import Geometry, TRAY_PARAMETERS, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.monitoring.limits import (bands_from_parameters,
                                                 drive_bands_from_parameters, LIMIT_PARAMETERS)
from shaker_twin.model.schema import values_from
from shaker_twin.model.sweep import SweepModel
from shaker_twin.parameters.files import (check_parameters_file, default_params_file,
                                          ParamsFileError)
from shaker_twin.parameters.registry import NODE_PARAMETERS, SHARED_PARAMETERS

if TYPE_CHECKING:     # the material model loads numba (about 40 MiB): only where it is used
    from shaker_twin.model.material.prediction import MaterialModel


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


#: What the static frames are made of: the kinematics node's parameters that place the trays.
FRAME_PARAMETERS = ('frame_id', *(f'trays.{tray}.deck_angle' for tray in TRAYS))


def static_frames(parameters: dict, mountings: dict | None = None) -> list[StaticFrame]:
    """Return the static frames of a kinematics node with ``parameters``, and of sensors.

    ``parameters`` holds the geometry, frame_id and deck angles; ``mountings`` maps a tray to
    its accelerometer's orientation quaternion in machine_frame.

    ``record`` calls it with the parameters the recorded kinematics node reports, ``rig_sim``
    with its parameters file's, so a bag's ``/tf_static`` is the machine it holds.
    """
    linkage = Linkage(Geometry.from_parameters(
        {k: v for k, v in parameters.items() if k.startswith('geometry.')}))
    values = values_from(NODE_PARAMETERS['kinematics'], parameters)
    return twin_frames(linkage, values['frame_id'],
                       {tray: values[f'trays.{tray}.deck_angle'] for tray in TRAYS}, mountings)


def static_frames_from_params_file(path: str | os.PathLike | None,
                                   mountings: dict | None = None) -> list[StaticFrame]:
    """Return :func:`static_frames` for the kinematics node of ``path`` (default: ours)."""
    path = resolve_params_file(path)
    return static_frames(check_parameters_file(path, 'kinematics'), mountings)


def crank_settings_from_params_file(path: str | os.PathLike | None) -> CrankStreamSettings:
    """Return how the kinematics node of ``path`` reads its crank stream (default: the package's).

    The offline tools read a recording with these, so that they accept the samples the node
    accepted and estimate the same angular acceleration.
    """
    path = resolve_params_file(path)
    try:
        return CrankStreamSettings.from_parameters(check_parameters_file(path, 'kinematics'))
    except ValueError as error:
        raise ParamsFileError(f'{path}: {error}') from None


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


def sweep_model(params_file, friction: float | None = None, namespace: str = '') -> SweepModel:
    """Return the sweep model the parameters file describes (default: the package's).

    ``namespace``: the one the nodes run in (``/line2``), whose sections of the file apply to
    them. Raises an error naming the file and the parameter when a value cannot be used.
    """
    path = resolve_params_file(params_file)
    machine = check_parameters_file(path, 'kinematics', f'{namespace}/kinematics')
    drive = _drive(path, machine)
    try:
        values = values_from((*TRAY_PARAMETERS, FRICTION, ROLLING_FRICTION, RESTITUTION),
                             machine)
        limits = values_from((*TRAY_PARAMETERS, *LIMIT_PARAMETERS),
                             check_parameters_file(path, 'monitor', f'{namespace}/monitor'))
        if friction is not None:
            values[FRICTION.name] = FRICTION.accept(friction)
    except ValueError as error:
        raise ParamsFileError(f'{path}: {error}') from None
    drive_bands, _ = drive_bands_from_parameters(limits)
    return SweepModel(drive,
                      {tray: values[f'trays.{tray}.deck_angle'] for tray in TRAYS},
                      values[FRICTION.name], bands_from_parameters(limits), drive_bands,
                      values[ROLLING_FRICTION.name], values[RESTITUTION.name])


def material_model(params_file, namespace: str = '',
                   overrides: dict | None = None) -> 'MaterialModel':
    """Return the material on the decks the parameters file describes (default: the package's).

    Read as the ``material`` node reads its file (in ``namespace``): its geometry, deck angles,
    material and decks; ``overrides`` replaces values (a command's options). Raises an error
    naming the file and the parameter when a value cannot be used.
    """
    from shaker_twin.model.material.prediction import MaterialModel
    path = resolve_params_file(params_file)
    parameters = {**check_parameters_file(path, 'material', f'{namespace}/material'),
                  **(overrides or {})}
    linkage = _linkage(path, parameters)
    try:
        deck_angles = values_from(TRAY_PARAMETERS, parameters)
        return MaterialModel(linkage, {tray: deck_angles[f'trays.{tray}.deck_angle']
                                       for tray in TRAYS},
                             material_from_parameters(parameters),
                             decks_from_parameters(parameters))
    except ValueError as error:
        raise ParamsFileError(f'{path}: {error}') from None
    except MaterialError as error:
        raise MaterialError(f'{path}: {error}', error.parameter) from None


#: Which node's section of a parameters file a parameter of the machine is read from, first
#: owner first: the crank's frequency from crank_driver, the geometry, deck angles and masses
#: from kinematics, the material and decks from material (each node reads its own).
MACHINE_OWNERS = ('crank_driver', 'kinematics', 'material')


def machine_parameters(params_file, namespace: str = '') -> dict:
    """Return every parameter of the machine the file describes, by name (defaults filled).

    What ``design`` starts from: the frequency, geometry, deck angles, masses, material and
    decks, each as the node that uses it reads the file (in ``namespace``). Raises an error
    naming the file and the parameter when a value cannot be used.
    """
    path = resolve_params_file(params_file)
    machine: dict = {}
    for node in reversed(MACHINE_OWNERS):
        try:
            machine.update(values_from(NODE_PARAMETERS[node], check_parameters_file(
                path, node, f'{namespace}/{node}')))
        except ValueError as error:
            raise ParamsFileError(f'{path}: {error}') from None
    return machine


def parameters_file_text(params_file, changes: dict, header: str) -> str:
    """Return a parameters file: every node's values, with ``changes`` applied.

    The values are those ``params_file`` gives each node; ``changes`` (name -> value) replace
    them wherever a node reads that parameter.
    The machine's shared parameters (material, decks, feed) go to a ``/**`` section, as the
    package's own file has them, so that every node and command reads the same; each node's
    own go to its section. It runs as it is with ``bringup --params-file`` and with every
    command's ``--params-file``. ``header`` (comment lines) comes first.
    """
    nominal = resolve_params_file(params_file)
    shared_names = {spec.name for spec in SHARED_PARAMETERS}

    def plain(value):
        return list(value) if isinstance(value, tuple) else value

    sections: dict[str, dict] = {'/**': {'ros__parameters': {}}}
    for node, specs in NODE_PARAMETERS.items():
        try:
            values = values_from(specs, check_parameters_file(nominal, node))
        except ValueError as error:
            raise ParamsFileError(f'{nominal}: {error}') from None
        values.update({name: value for name, value in changes.items() if name in values})
        for name in [name for name in values if name in shared_names]:
            sections['/**']['ros__parameters'][name] = plain(values.pop(name))
        sections[node] = {'ros__parameters': {name: plain(value)
                                              for name, value in values.items()}}
    return header + yaml.safe_dump(sections, sort_keys=False, default_flow_style=None)
