# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Errors raised by the bag tools."""

from shaker_twin.process import UserError


class BagError(UserError):
    """A bag that cannot be used: missing, empty, corrupt, or without what is asked of it.

    The message names the bag, the topic or the type at fault.
    """
