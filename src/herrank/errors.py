"""Errors that the CLI turns into one clear line on stderr and exit code 2."""


class UsageError(Exception):
    """Bad user input (unknown env, bad count, corrupt checkpoint...). No traceback is shown."""
