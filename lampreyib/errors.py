"""The one exception type users see for bad input; the CLI prints it as a single line."""


class LampreyError(ValueError):
    """Bad input or an impossible request, with a message that names the problem."""


class Terminated(LampreyError):
    """A run stopped by SIGTERM (a batch system's time limit, `kill`) after writing a
    checkpoint at the step it had reached; the command line exits with status 143."""


def check_number(what, name, v, positive=True, allow_zero=False):
    """``v`` as a float, or LampreyError naming ``what name`` (e.g. "body parameter E").

    It must be a finite real number (not a bool); with ``positive`` also > 0 (≥ 0 with
    ``allow_zero``)."""
    import math
    import numbers

    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
        raise LampreyError(f"{what} {name} = {v!r}; expected a finite number")
    if positive and (v < 0 or (v == 0 and not allow_zero)):
        raise LampreyError(f"{what} {name} = {v!r}; expected {'≥' if allow_zero else '>'} 0")
    return float(v)
