# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A rig: accelerometers, the simulated rig, harmonic fit, validation, calibration."""
