# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""shaker_twin: the digital twin of a crank-driven three-tray shaking conveyor.

``shaker_twin.model`` is the pure numpy model (no rclpy); ``shaker_twin.cli`` holds the
commands. See README.md.
"""

__version__ = '0.12.5'
