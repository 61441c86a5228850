# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Launch-free startup: start the twin's nodes from a Python script, watch them, stop them.

:class:`~shaker_twin.startup.twin.Twin` is the public API (see ``examples/``);
:mod:`~shaker_twin.startup.processes` the process supervision it and ``bringup`` share.
"""

from shaker_twin.startup.twin import (ChildExited, IncompleteRecording, Recording, StartupError,
                                      Twin)

__all__ = ['ChildExited', 'IncompleteRecording', 'Recording', 'StartupError', 'Twin']
