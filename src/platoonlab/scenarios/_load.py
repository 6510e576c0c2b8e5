"""Loading scenarios from TOML files and the built-in library."""

from __future__ import annotations

import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from platoonlab._args import got, require_path
from platoonlab._files import input_problem, read_input_text, require_file_name
from platoonlab.errors import ArgumentError, ScenarioError
from platoonlab.scenarios._scenario import Scenario, from_mapping

_BUILTIN_PACKAGE = "platoonlab.scenarios.builtin"


def builtin_names() -> list[str]:
    """Names of the built-in scenarios.

    Returns
    -------
    list of str
        Sorted; each is a file ``<name>.toml`` of ``platoonlab.scenarios.builtin``.
    """
    files = resources.files(_BUILTIN_PACKAGE).iterdir()
    return sorted(f.name[:-5] for f in files if f.name.endswith(".toml"))


def builtin_description(name: str) -> str:
    """First comment line of a built-in scenario file.

    Parameters
    ----------
    name : str
        A name from :func:`builtin_names`.

    Returns
    -------
    str
        The line without its ``#`` (empty if the file has no comment).
    """
    text = resources.files(_BUILTIN_PACKAGE).joinpath(f"{name}.toml").read_text("utf-8")
    for line in text.splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML text, any failure (syntax, nesting too deep to parse) as one-line error.

    Raises
    ------
    ScenarioError
        Naming ``source``: not valid TOML, or nested deeper than Python's recursion allows.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", f"not valid TOML ({exc})") from None
    except RecursionError:
        raise ScenarioError(source, "", "not valid TOML here (arrays or tables nested too "
                                        "deeply to read)") from None


def _parse(text: str, source: str, base_dir: Path | None = None) -> Scenario:
    data = parse_toml(text, source)
    try:
        return from_mapping(data, source=source, base_dir=base_dir)
    except RecursionError:
        raise ScenarioError(source, "", "values nested too deeply") from None


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """Load a built-in scenario by name, or a TOML scenario file by path.

    Parameters
    ----------
    name_or_path : str or path
        A built-in name (see ``platoonlab scenarios``) or the path of a ``.toml`` file.

    Returns
    -------
    Scenario
        Validated and immutable.

    Raises
    ------
    ScenarioError
        If the name is empty, the file does not exist, is a directory or not a regular file,
        is larger than :data:`platoonlab._files.MAX_INPUT_BYTES`, is not UTF-8 TOML, or a
        key is invalid (names file and key); a file the scenario refers to
        (``leader.profile.file``) is read relative to the scenario file's directory. A UTF-8
        byte-order mark is accepted.
    ArgumentError
        If ``name_or_path`` is not a string or a path (``None``, a number, a mapping).
    """
    require_path(name_or_path, "load_scenario", "name_or_path")
    text_name = str(name_or_path)
    if text_name in builtin_names():
        text = resources.files(_BUILTIN_PACKAGE).joinpath(f"{text_name}.toml").read_text("utf-8")
        return _parse(text, f"<builtin:{text_name}>")
    require_file_name(text_name, "scenario")
    path = Path(name_or_path)
    problem = input_problem(path)
    if problem == "no such file":
        known = ", ".join(builtin_names())
        raise ScenarioError(text_name, "", f"no such file, and not a built-in scenario ({known})")
    text = read_input_text(path, text_name)
    # relative file names inside the scenario (leader.profile.file) refer to its directory
    return _parse(text, str(path), path.parent)


def require_scenario(value: Any, function: str, argument: str = "scenario") -> Scenario:
    """``value`` as a :class:`Scenario`: itself, or loaded from a built-in scenario's name or
    a TOML file's path (:func:`load_scenario`), for a function that takes either.

    Raises
    ------
    ArgumentError
        Naming ``function`` and ``argument``, for anything else (``None``, a number).
    ScenarioError
        From :func:`load_scenario`.
    """
    if isinstance(value, Scenario):
        return value
    if isinstance(value, str | os.PathLike):
        return load_scenario(require_path(value, function, argument))
    raise ArgumentError(function, argument, "must be a Scenario, a built-in scenario name or "
                                            f"the path of a TOML file, {got(value)}")
