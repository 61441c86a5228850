# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Entry points: thin command-line shells around the model, the nodes and the bag tools."""
