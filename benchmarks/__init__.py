# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmarks: one script per benchmark; results go into BENCHMARKS.md."""
