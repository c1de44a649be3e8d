"""The one exception type for bad input: its message is a single line a person can act on.

Commands turn it into exit status 2, ROS nodes into `success = false`.
"""
from __future__ import annotations

import argparse
from typing import NoReturn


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
