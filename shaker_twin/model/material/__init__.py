# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The material on the decks: conveying, screening, and the flow through the three trays."""
