# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The DEM check of the material model: cases, Yade scripts, runner, comparison."""
