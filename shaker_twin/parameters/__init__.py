# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Parameters: who takes what, reading and checking files as the nodes do, and the machine.

- :mod:`~shaker_twin.parameters.registry`: which node takes which parameters (the schemas
  themselves live beside the model they describe, as ``*_PARAMETERS`` of ``shaker_twin.model``);
- :mod:`~shaker_twin.parameters.files`: reading ``ros__parameters`` files and checking them;
- :mod:`~shaker_twin.parameters.machine`: a file's linkage, drive, crank stream and sweep model.

Declaring them on a node is :mod:`shaker_twin.nodes.declare`.
"""
