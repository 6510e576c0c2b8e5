"""The records a reproduction is made of: claim rows, discrepancies, figures, text blocks.

Plain data, no computation: every chapter module (``_constant_delay``, ``_varying_delay``,
``_baselines``, ``_certificates``, ``_margins``, ``_discrepancies``, ``_beyond``) fills these,
and :mod:`platoonlab.reproduce._report` is the one place that turns them into Markdown and
HTML. Text may use two inline marks, ```code``` and ``**bold**``; the renderer escapes
everything else for the format it writes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal


@dataclass(frozen=True)
class ClaimRow:
    """One line of the table "the seed says / we get / agrees?"."""

    section: str
    claim: str
    seed_says: str
    we_get: str
    agrees: bool | None
    evidence: str = ""


@dataclass(frozen=True)
class Discrepancy:
    """Something in the seed that does not hold as printed, with the evidence."""

    title: str
    seed: str
    evidence: str
    resolution: str


@dataclass(frozen=True)
class FigureEntry:
    """A figure file with the statement of the seed it reproduces."""

    file: str
    caption: str
    statement: str


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of text."""

    text: str
    kind: Literal["paragraph"] = "paragraph"


@dataclass(frozen=True)
class Bullets:
    """A bulleted list."""

    items: list[str]
    kind: Literal["bullets"] = "bullets"


@dataclass(frozen=True)
class Table:
    """A table: one header row and rows of as many cells (text, escaped by the renderer)."""

    header: list[str]
    rows: list[list[str]] = field(default_factory=list)
    kind: Literal["table"] = "table"

    def __post_init__(self) -> None:
        for row in self.rows:
            if len(row) != len(self.header):
                raise ValueError(f"table row has {len(row)} cells, the header {len(self.header)}")


Block = Paragraph | Bullets | Table
"""A piece of a section's text."""


@dataclass(frozen=True)
class FigureSpec:
    """A figure of the "Beyond the seed" section as plain data.

    ``kind`` names the :mod:`platoonlab.plotting` function (``"signal_panels"``,
    ``"bar_panels"`` or ``"objective_curve"``) and ``args`` its keyword arguments.
    """

    file: str
    caption: str
    kind: str
    args: dict[str, Any]


@dataclass
class BeyondFeature:
    """One subsection of "Beyond the seed": title, text, its figure and the numbers it quotes."""

    key: str
    title: str
    blocks: list[Block]
    figure: FigureSpec | None = None
    numbers: dict[str, Any] = field(default_factory=dict)


@dataclass
class ReproductionReport:
    """Everything the reproduction computed (figures, claims, discrepancies, versions)."""

    out_dir: Path
    quick: bool
    rows: list[ClaimRow] = field(default_factory=list)
    discrepancies: list[Discrepancy] = field(default_factory=list)
    figures: list[FigureEntry] = field(default_factory=list)
    baselines: list[Block] = field(default_factory=list)
    """§5.3: the documented baselines under the seed's delay."""
    margins: list[Block] = field(default_factory=list)
    """Runs at the exact margin and the conservatism of the certificates."""
    beyond: list[BeyondFeature] = field(default_factory=list)
    """Features of "Beyond the seed" (the seed's §6, future work), each with its figure."""
    versions: dict[str, str] = field(default_factory=dict)
    date: str = ""
    html_path: Path | None = None
    markdown_path: Path | None = None

    @property
    def n_rows(self) -> int:
        """Number of claims checked."""
        return len(self.rows)

    @property
    def n_agree(self) -> int:
        """Claims that agree."""
        return sum(1 for r in self.rows if r.agrees)
