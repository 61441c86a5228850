# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What every command shares: turning user mistakes into one line and exit code 2."""

import os
import sys
from typing import Callable, Sequence

from shaker_twin.process import EXIT_OK, EXIT_USAGE, user_error_line, USER_ERRORS

#: What rclpy raises for --ros-args that rcl cannot use.
ROS_ARG_ERRORS = ('RCLError', 'UnknownROSArgsError', 'RCLInvalidROSArgsError')


def run_command(prog: str, body: Callable[[Sequence[str] | None], int],
                argv: Sequence[str] | None) -> int:
    """Run ``body(argv)``; a user error becomes ``prog: error: ...`` on stderr and exit 2."""
    try:
        return body(argv)
    except USER_ERRORS as error:
        print(user_error_line(prog, error), file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:
        # Output piped into head and closed: not an error of ours; keep Python quiet at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as error:
        # a file or folder the user named cannot be read or written
        where = f': {error.filename}' if error.filename else ''
        print(f'{prog}: error: {error.strerror or error}{where}', file=sys.stderr)
        return EXIT_USAGE
    except Exception as error:  # noqa: B902 - rclpy's refusals of --ros-args, else re-raised
        # rcl refuses bad --ros-args (an invalid namespace, an unknown flag) when rclpy starts;
        # matched by name, so that the offline commands need not import rclpy
        if type(error).__module__.startswith('rclpy') and type(error).__name__ in ROS_ARG_ERRORS:
            print(user_error_line(prog, f'--ros-args: {error}'), file=sys.stderr)
            return EXIT_USAGE
        raise
