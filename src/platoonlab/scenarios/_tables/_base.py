"""What every scenario table shares: the registry record, the reading context, replace rules.

Each table of a scenario file has one module in this package holding its spec (frozen,
validated, SI units), its reader (a strict :class:`~platoonlab.scenarios._reader.Reader`
gives one-line errors naming the file and the dotted key) and its writer (the table as a
mapping, so that ``from_mapping(s.to_dict()) == s``). :data:`platoonlab.scenarios._tables.TABLES`
lists them in reading order.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from platoonlab.scenarios._reader import Reader

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario
    from platoonlab.vehicles import VehicleParameters

Fields = dict[str, Any]
"""Scenario fields by name (what a table's reader gives)."""


def base_dir_of(source: str) -> Path:
    """Directory that relative file names in the scenario ``source`` refer to.

    A file's own directory; the built-in library's directory for ``<builtin:...>``; else the
    current directory.
    """
    if source.startswith("<builtin:"):
        return Path(str(resources.files("platoonlab.scenarios.builtin")))
    path = Path(source)
    if not source.startswith("<") and path.is_file():
        return path.parent
    return Path.cwd()


class SeenFields(dict[str, Any]):
    """The :class:`Scenario` fields read so far, remembering which of them were looked up
    (:attr:`seen`): what a table's reading depends on, so that it is read again only when
    one of them changes (:func:`~platoonlab.scenarios._scenario.with_keys`)."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[str] = set()

    def __getitem__(self, key: str) -> Any:
        self.seen.add(key)
        return super().__getitem__(key)

    def get(self, key: str, default: Any = None) -> Any:  # type: ignore[override]
        self.seen.add(key)
        return super().get(key, default)

    def __contains__(self, key: object) -> bool:
        self.seen.add(str(key))
        return super().__contains__(key)


@dataclass
class ReadContext:
    """What the tables read so far give the ones read after them.

    Attributes
    ----------
    source : str
        The scenario's file name (for messages and relative file names).
    explicit_base_dir : Path or None
        Directory relative file names refer to, if given (else the one of ``source``).
    fields : SeenFields
        The :class:`Scenario` fields read so far (and which of them a table looked up).
    followers_key : str
        The key that set the number of followers (``followers.count`` or
        ``followers.positions``), named when the platoon is too large.
    used_files : bool
        Whether a table asked for :attr:`base_dir`, i.e. read a file (a leader profile, a
        custom law): such a table is read again for every change of the scenario.
    """

    source: str
    explicit_base_dir: Path | None = None
    fields: SeenFields = field(default_factory=SeenFields)
    followers_key: str = "followers.count"
    used_files: bool = False

    @property
    def base_dir(self) -> Path:
        """Directory relative file names (``leader.profile.file``) refer to."""
        self.used_files = True
        if self.explicit_base_dir is not None:
            return self.explicit_base_dir
        return base_dir_of(self.source)

    @property
    def duration(self) -> float:
        """The scenario's duration, s."""
        return float(self.fields["duration"])

    @property
    def vehicle(self) -> VehicleParameters:
        """The default vehicle (``[vehicle]``)."""
        return self.fields["vehicle"]  # type: ignore[no-any-return]

    @property
    def n_followers(self) -> int:
        """Number of followers (``[followers]``)."""
        return int(self.fields["followers"].count)


@dataclass(frozen=True)
class Table:
    """One table of the scenario format.

    Attributes
    ----------
    key : str
        Its name in the file (``"delay"``).
    read : callable
        ``read(reader, context) -> fields``: validates the table and returns the
        :class:`Scenario` fields it fills. The caller then refuses unknown keys (a reader may
        do so earlier, to report them before a check on the whole table).
    write : callable
        ``write(scenario) -> mapping or None``: the table as data (``None``: left out, it
        holds only its defaults).
    required : bool
        Whether the file must have it.
    optional : bool
        Read only when present (its absence means something else than its defaults: no
        ``[communication]`` is the seed's continuous model).
    prepare : callable or None
        ``prepare(data, dotted)``: the table's rules for :meth:`Scenario.replace`, applied to
        ``scenario.to_dict()`` before the dotted keys are written into it.
    check : callable or None
        ``check(context)``: a rule run once every table is read, for a key of this table
        that needs a table read after it (raises a :class:`ScenarioError`).
    """

    key: str
    read: Callable[[Reader, ReadContext], Fields]
    write: Callable[[Scenario], Any]
    required: bool = False
    optional: bool = False
    prepare: Callable[[dict[str, Any], Mapping[str, Any]], None] | None = None
    check: Callable[[ReadContext], None] | None = None


def subtable(data: Mapping[str, Any], path: str) -> dict[str, Any] | None:
    """The table at dotted ``path`` of ``data``, or ``None`` if there is none."""
    node: Any = data
    for part in path.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node if isinstance(node, dict) else None


def reset_kind(data: dict[str, Any], dotted: Mapping[str, Any], path: str,
               kept: tuple[str, ...] = ()) -> None:
    """A new ``<path>.kind`` in ``dotted`` discards the old kind's parameters of ``path``
    (the kind-independent keys ``kept`` stay)."""
    new_kind = dotted.get(f"{path}.kind")
    old = subtable(data, path)
    if new_kind is None or old is None or new_kind == old.get("kind"):
        return
    parent_path, _, name = path.rpartition(".")
    parent = subtable(data, parent_path) if parent_path else data
    assert parent is not None
    parent[name] = {"kind": new_kind, **{k: old[k] for k in kept if k in old}}


def as_data(value: Any) -> Any:
    """A spec value as plain data: tuples become lists (recursively)."""
    if isinstance(value, tuple):
        return [as_data(v) for v in value]
    return value


__all__ = ["Fields", "ReadContext", "SeenFields", "Table", "as_data", "base_dir_of", "reset_kind",
           "subtable"]
