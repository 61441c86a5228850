# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Design for a target: the parameters that give the figures a user asks for (``design``).

:mod:`.figures` names the figures and computes them for batches of candidate machines;
:mod:`.search` states a problem (free parameters, targets, an objective, constraints) and
solves it with scipy's optimizers.
"""
