# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The drive's dynamics: crank torque, power, and the loads on the frame."""
