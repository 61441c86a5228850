# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The linkage: geometry, exact kinematics, the crank's speed law and stream, figures, frames."""
