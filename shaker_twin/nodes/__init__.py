# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The ROS 2 nodes: thin rclpy shells around shaker_twin.model.

``messages`` does every conversion between numbers and messages, ``params`` every parameter
declaration; the nodes only wire topics, timers and parameters to the model.
"""
