# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The monitor's rules: g-level bands and levels, and the watching of a rig's accelerometers."""
