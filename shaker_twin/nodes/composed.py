# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Several of the package's nodes in one process, on one executor (ROS 2's composition).

``python -m shaker_twin.nodes.composed kinematics foxglove_server [--ros-args ...]`` makes each
node as its own executable would, with the same ROS arguments (each node takes its own sections
of the parameters files, its own name and parameters), and spins them together
(:func:`~shaker_twin.nodes.spin.spin_nodes`). A message one of them publishes reaches another
one's subscription through Fast DDS's delivery within a process: no shared memory, no socket,
no receive thread woken per sample.

That is why ``bringup --foxglove`` (and the startup API's ``Twin(foxglove=PORT)``) serve the
viewer from the kinematics process, which publishes eleven of the twin's twelve 1 kHz streams:
with a viewer on every channel the server there added a fifth to three fifths of what it adds as
a process of its own, in three runs (BENCHMARKS.md, "foxglove"; docs/nodes.md).
"""

import importlib
import sys
from typing import Callable, Sequence

from rclpy.node import Node

from shaker_twin.nodes.spin import spin_nodes
from shaker_twin.process import EXIT_USAGE

PROG = 'composed'


#: Each node of the package: the module and the class it is made from.
NODE_CLASSES = {'crank_driver': ('shaker_twin.nodes.crank_driver', 'CrankDriver'),
                'kinematics': ('shaker_twin.nodes.kinematics', 'KinematicsNode'),
                'monitor': ('shaker_twin.nodes.monitor', 'MonitorNode'),
                'rig': ('shaker_twin.nodes.rig', 'RigNode'),
                'material': ('shaker_twin.nodes.material', 'MaterialNode'),
                'foxglove_server': ('shaker_twin.nodes.foxglove_server', 'FoxgloveServer')}


def node_class(name: str) -> Callable[..., Node]:
    """Return the class of the package's node ``name``; LookupError names the known ones."""
    if name not in NODE_CLASSES:
        raise LookupError(f'unknown node {name!r}; the package has {", ".join(NODE_CLASSES)}')
    module, cls = NODE_CLASSES[name]
    # imported here: each brings its model (the material's, the SDK's) only where it runs
    return getattr(importlib.import_module(module), cls)


def main(args: Sequence[str] | None = None) -> int:
    """Run the nodes named before ``--ros-args`` together until Ctrl-C or SIGTERM."""
    arguments = list(sys.argv if args is None else args)
    end = arguments.index('--ros-args') if '--ros-args' in arguments else len(arguments)
    names = arguments[1:end]
    if not names or len(set(names)) != len(names):
        print(f'{PROG}: error: name each node to run once: python -m shaker_twin.nodes.composed '
              'NODE [NODE ...] [--ros-args ...]', file=sys.stderr)
        return EXIT_USAGE
    try:
        classes = {name: node_class(name) for name in names}
    except LookupError as error:
        print(f'{PROG}: error: {error.args[0]}', file=sys.stderr)
        return EXIT_USAGE
    return spin_nodes(classes, [arguments[0], *arguments[end:]])


if __name__ == '__main__':
    sys.exit(main())
