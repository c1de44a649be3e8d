"""The one exception type for bad input: its message is a single line a person can act on.

Commands turn it into exit status 2, ROS nodes into `success = false`.
"""


class PalmInputError(ValueError):
    """Bad input (part file, plan file, request or parameter)."""
