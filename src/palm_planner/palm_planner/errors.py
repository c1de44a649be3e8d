"""The one exception type for bad input: its message is a single line a person can act on.

Commands turn it into exit status 2, ROS nodes into `success = false`; an exception that no
input explains is a bug, exit status 3 (`internal_error`), never 1, which says no plan exists.
"""
from __future__ import annotations

import argparse
import sys
import traceback
from typing import NoReturn

EXIT_INTERNAL_ERROR = 3


def one_line(text: object) -> str:
    """Collapse whitespace runs (newlines included) so a message is always a single line."""
    return " ".join(str(text).split())


class PalmInputError(ValueError):
    """Bad input (part file, plan file, request or parameter)."""


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are a PalmInputError (one line, exit 2) instead of a usage
    dump and exit."""

    def error(self, message: str) -> NoReturn:
        if message.endswith("expected one argument"):
            # (argparse takes a value such as -1:left for an option of its own)
            message += " (a value that starts with '-' goes as --option=VALUE)"
        raise PalmInputError(f"usage: {message}")


def internal_error(prog: str, exc: BaseException) -> int:
    """Report an exception no input explains (a bug) as a command's result: the traceback,
    then one line naming it; EXIT_INTERNAL_ERROR."""
    traceback.print_exception(exc, file=sys.stderr)
    print(f"{prog}: internal error (a bug, please report it with the input): {type(exc).__name__}: {one_line(exc)}",
          file=sys.stderr)
    return EXIT_INTERNAL_ERROR
