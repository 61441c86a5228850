# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Every topic name and diagnostic status name of the twin, once (the contract's).

Topics are relative, so a namespace moves them all; ``/diagnostics`` is absolute, as every
diagnostics tool expects. The nodes, the commands and the tests take their names from here.
"""

from shaker_twin.model.mechanism.geometry import TRAYS

CRANK = 'crank/joint_state'
#: The speed the drive is commanded to [rad/s] (std_msgs/Float64, latched): where a ramp or
#: sweep ends; the monitor tells a run-up from a fault by it.
CRANK_TARGET = 'crank/target_speed'
#: What kinematics publishes per tray, in this order.
TRAY_KINDS = ('pose', 'twist', 'accel')
CRANK_WRENCH = 'drive/crank_wrench'
FRAME_WRENCH = 'drive/frame_wrench'
DRIVE = (CRANK_WRENCH, FRAME_WRENCH)
MARKERS = 'linkage/markers'
DIAGNOSTICS = '/diagnostics'
#: Static transforms, absolute as tf2 has them (a namespaced twin names its own frames).
TF_STATIC = '/tf_static'


def tray(name: str, kind: str) -> str:
    """Return the topic of tray ``name``'s ``kind`` (pose, twist or accel)."""
    return f'trays/{name}/{kind}'


def rig_imu(name: str) -> str:
    """Return the topic of a rig's accelerometer on tray ``name``."""
    return f'rig/{name}/imu'


def rig_accel(name: str) -> str:
    """Return the topic of the monitor's reading of that accelerometer (machine_frame)."""
    return f'rig/{name}/accel'


#: The twin's high-rate outputs, as kinematics publishes them for every crank sample.
#: The material node's figures per tray, and per product.
MATERIAL_TRAY_FIGURES = ('speed_m_s', 'bed_depth_m', 'rate_in_kg_s', 'rate_through_kg_s',
                         'rate_over_end_kg_s')


def material_figure(name: str, figure: str) -> str:
    """Return the topic of the material node's ``figure`` of tray ``name`` (std_msgs/Float64)."""
    return f'material/{name}/{figure}'


def product_rate(name: str) -> str:
    """Return the topic of the product tray ``name`` delivers [kg/s] (std_msgs/Float64)."""
    return f'material/products/{name}/rate_kg_s'


OUTPUTS = tuple(tray(name, kind) for name in TRAYS for kind in TRAY_KINDS) + DRIVE
#: The accelerations the monitor judges, per tray.
TRAY_ACCELERATIONS = {name: tray(name, 'accel') for name in TRAYS}
#: Everything the twin publishes (what ``record`` records when no topic is named).
TWIN = (CRANK, *OUTPUTS, MARKERS, DIAGNOSTICS)


def status_prefix(fully_qualified_name: str) -> str:
    """Return what a node's status names start with: its name with its namespace, no slash.

    ``/monitor`` gives ``monitor`` (the contract's ``monitor: upper tray``), ``/line2/monitor``
    gives ``line2/monitor``.
    """
    return fully_qualified_name.lstrip('/')


def tray_status(node: str, name: str) -> str:
    """Return the name of a monitor's status of tray ``name`` (``monitor: upper tray``)."""
    return f'{node}: {name} tray'


def rig_status(node: str, name: str) -> str:
    """Return the name of a monitor's status of a rig's tray ``name`` (``monitor: upper rig``)."""
    return f'{node}: {name} rig'


def drive_status(node: str) -> str:
    """Return the name of a monitor's status of the drive (``monitor: drive``)."""
    return f'{node}: drive'


def twin_status(node: str) -> str:
    """Return the name of a monitor's status of the twin keeping up (``monitor: twin``)."""
    return f'{node}: twin'


def crank_input_status(node: str) -> str:
    """Return the name of the kinematics node's status of its input."""
    return f'{node}: crank input'
