# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Bag IO on rosbags: bulk reading of the twin's topics into arrays, and writing bags.

Knows nothing of rclpy, so the offline tools (validate, the rig simulator) need no ROS graph.
"""

from shaker_twin.bags.errors import BagError

__all__ = ['BagError']
