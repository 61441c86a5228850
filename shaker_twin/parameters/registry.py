# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Which node takes which parameters: the one registry, without rclpy.

The nodes declare exactly these; ``config/shaker_twin.yaml`` and the tables of docs/ hold the
same (tests keep them equal); and every parameters file a node or a command reads is checked
against them (:func:`shaker_twin.parameters.files.check_parameters_file`), so a misspelt key is an
error instead of a silently ignored line.
"""

import difflib
from typing import Iterable

from shaker_twin.model.drive.loads import DYNAMICS_PARAMETERS
from shaker_twin.model.material.properties import DECK_PARAMETERS, MATERIAL_PARAMETERS
from shaker_twin.model.mechanism.crank_stream import CRANK_STREAM_PARAMETERS
from shaker_twin.model.mechanism.geometry import GEOMETRY_PARAMETERS, TRAY_PARAMETERS, TRAYS
from shaker_twin.model.mechanism.speed_law import DRIVE_PARAMETERS
from shaker_twin.model.monitoring.limits import LIMIT_PARAMETERS
from shaker_twin.model.monitoring.rig_watch import rig_parameters
from shaker_twin.model.rig.simulation import RIG_PARAMETERS
from shaker_twin.model.schema import ParameterSpec

#: The kinematics node's own parameters (besides the geometry and the decks).
KINEMATICS_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('frame_id', 'machine_frame', '', 'frame of every pose, twist, accel and '
                  'marker'),
    ParameterSpec('marker_rate_hz', 30.0, 'Hz', 'rate of linkage/markers (0: none)',
                  minimum=0.0, maximum=1000.0),
    *CRANK_STREAM_PARAMETERS,
)

#: The material node's own parameters (besides the material, the decks and the machine).
MATERIAL_NODE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('motion_source', 'twin', '', "the trays' motion the material follows, at the "
                  "crank's speed: twin (the linkage's) or rig (scaled to what the accelerometers "
                  'rig/<tray>/imu measure)', choices=('twin', 'rig')),
    ParameterSpec('update_rate_hz', 2.0, 'Hz', 'rate of the material figures and statuses',
                  minimum=0.1, maximum=20.0),
    ParameterSpec('motion_timeout_s', 1.0, 's', "a tray's motion unheard this long: STALE",
                  minimum=0.05, maximum=60.0),
)

#: The Foxglove server's parameters.
FOXGLOVE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('host', '127.0.0.1', '', 'address the Foxglove WebSocket server listens on '
                  '(127.0.0.1: this machine only; 0.0.0.0: every network it is on)'),
    ParameterSpec('port', 8765, '', 'its port (0: a free one, logged)', minimum=0,
                  maximum=65535),
    ParameterSpec('max_rate_hz', 100.0, 'Hz', "rate the twin's 1 kHz streams are thinned to "
                  'for the viewer (the newest message at each tick)', minimum=1.0,
                  maximum=1000.0),
)

#: The crank's JointState entry: the monitor reads the crank's speed from it too.
_CRANK_JOINT = next(spec for spec in CRANK_STREAM_PARAMETERS if spec.name == 'crank.joint')
#: What the monitor watches a rig's accelerometers with.
_RIG_WATCH = rig_parameters(TRAYS)

#: Every node's parameters, by node name.
NODE_PARAMETERS: dict[str, tuple[ParameterSpec, ...]] = {
    'crank_driver': DRIVE_PARAMETERS,
    'kinematics': (*GEOMETRY_PARAMETERS, *TRAY_PARAMETERS, *DYNAMICS_PARAMETERS,
                   *KINEMATICS_PARAMETERS),
    'monitor': (*LIMIT_PARAMETERS, *TRAY_PARAMETERS, _CRANK_JOINT, *_RIG_WATCH),
    # the simulated rig: its drive as crank_driver's, its geometry and encoder mounting as the
    # kinematics', its sensors' mountings as the monitor's, and its own sensors and faults
    'rig': (*(spec for spec in DRIVE_PARAMETERS
              if spec.name in ('frequency_hz', 'ramp_time_s', 'publish_rate_hz', 'hold')),
            *GEOMETRY_PARAMETERS,
            *(spec for spec in CRANK_STREAM_PARAMETERS if spec.name.startswith('crank.')),
            *RIG_PARAMETERS,
            *(spec for spec in _RIG_WATCH if '.mounting.' in spec.name)),
    # the material on the decks: it follows the trays' motion (the geometry gives its shape)
    # (with motion_source rig it reads the accelerometers as the monitor does: their frames
    # and mountings)
    'material': (*MATERIAL_PARAMETERS, *DECK_PARAMETERS, *GEOMETRY_PARAMETERS, *TRAY_PARAMETERS,
                 *MATERIAL_NODE_PARAMETERS, _CRANK_JOINT,
                 *(spec for spec in _RIG_WATCH if spec.name.startswith(
                     tuple(f'rig.{tray}.' for tray in TRAYS)))),
    # the live twin in the Foxglove app (bringup --foxglove)
    'foxglove_server': FOXGLOVE_PARAMETERS,
}

#: Parameters of the machine that the commands read too (the material: ``screening``,
#: ``sweep``'s friction, ``bringup``'s report).
SHARED_PARAMETERS: tuple[ParameterSpec, ...] = (*MATERIAL_PARAMETERS, *DECK_PARAMETERS)

#: Parameters that were renamed, and their new names (a file with the old one is told so).
RENAMED_PARAMETERS = {'conveying.friction': 'material.friction'}

#: Every parameter any part of shaker_twin reads, by name.
ALL_PARAMETERS: dict[str, ParameterSpec] = {
    spec.name: spec for specs in (*NODE_PARAMETERS.values(), SHARED_PARAMETERS) for spec in specs}

#: Parameters every ROS 2 node has, which a parameters file may set for any of them.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """Return ``'; did you mean <nearest>?'`` for a misspelt parameter name, or ''."""
    close = difflib.get_close_matches(name, sorted(known), n=1)
    return f'; did you mean {close[0]}?' if close else ''
