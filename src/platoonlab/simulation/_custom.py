"""What a run of a custom law (``[controller] kind = "custom"``) adds: one-line errors for a
law numba cannot compile and for a law that returned NaN (``docs/controllers.md``).

Both are the user's input at fault, so both are :class:`~platoonlab.errors.ScenarioError`
on ``controller.law`` naming the law's file and function (exit 2 on the command line, nothing
written): numba's message is reduced to its first informative line and the line of the law
it points at.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from platoonlab.errors import ScenarioError, shorten

_NOISE = ("Failed in ", "During:", "raised from", "No implementation of function",
          "There are ", "- Of which", "Overload", "With argument", "Rejected as",
          ">>>", "^", "Enable logging", "This error may have been caused")
NO_ALLOCATION = ("uses something that needs memory allocated at run time (a dict, a list, a "
                 "string, an array or an object), which a compiled law cannot: compute with "
                 "numbers and tuples of numbers only")


def _location(message: str, filename: str) -> str:
    """`` (line N)`` of the first place in ``filename`` numba's message points at."""
    for match in re.finditer(r'File "([^"]+)", line (\d+)', message):
        if match.group(1) == filename or filename.endswith(match.group(1)):
            return f" (line {match.group(2)})"
    return ""


def first_reason(message: str) -> str:
    """The first informative line of a numba error message (not its pipeline headers)."""
    for raw in message.splitlines():
        line = raw.strip()
        if line and not line.startswith(_NOISE):
            return line
    return message.strip().splitlines()[0] if message.strip() else "unknown error"


def _direct_compile_message(function: Any, record: Any) -> str | None:
    """numba's message when compiling the law function alone (with memory management), or
    None if that compiles."""
    from numba import njit, types

    triple = types.UniTuple(types.float64, 3)
    signature = (record, *([types.float64] * 6), triple, triple)
    try:
        njit(function).compile(signature)
    except Exception as exc:  # numba raises many kinds; any of them is the law's fault
        return str(exc)
    return None


def law_compile_error(scenario: Any, exc: Exception, record: Any) -> ScenarioError:
    """The one-line error for a custom law whose compiled part failed to build (``exc``);
    ``record`` is numba's type of its parameters (``p``)."""
    ref = scenario.controller.law
    function = ref.function()
    filename = function.__code__.co_filename
    message = str(exc)
    if "NRT required" in message:  # it would compile with memory management: it allocates
        reason = NO_ALLOCATION
    else:  # the law alone gives numba's message about the law's own lines
        message = _direct_compile_message(function, record) or message
        reason = shorten(first_reason(message), 200)
    return ScenarioError(scenario.source, "controller.law",
                         f"{ref.display} cannot be compiled by numba: {reason}"
                         f"{_location(message, filename)}")


def check_no_nan(scenario: Any, workspace: Any, t_stop: float) -> None:
    """Raise a :class:`ScenarioError` if the custom law returned NaN or raised an exception
    during the run (the law records it in ``workspace`` row
    :data:`~platoonlab.model._custom.NAN_ROW`)."""
    from platoonlab.model._custom import NAN_ROW

    n = scenario.n_followers + 1
    marks = np.asarray(workspace[NAN_ROW, 1:n])
    hit = np.flatnonzero(marks != 0.0)
    if hit.size == 0:
        return
    first = int(hit[np.argmin(np.abs(marks[hit]))])
    ref = scenario.controller.law
    raised = marks[first] < 0.0
    raise ScenarioError(scenario.source, "controller.law",
                        f"{ref.display} {'raised an exception' if raised else 'returned NaN'} "
                        f"for follower {first + 1} at t = {abs(marks[first]) - 1.0:.6g} s "
                        f"(the run stopped at {t_stop:.6g} s"
                        f"{'; call the law in Python there to see the exception' if raised else ''})")
