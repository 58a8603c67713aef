"""The one exception type users see for bad input; the CLI prints it as a single line."""


class LampreyError(ValueError):
    """Bad input or an impossible request, with a message that names the problem."""
