"""``platoonlab reproduce``: the seed's experiments, figures and claims, checked."""

from platoonlab.reproduce._records import ClaimRow, Discrepancy, ReproductionReport
from platoonlab.reproduce._run import reproduce

__all__ = ["ClaimRow", "Discrepancy", "ReproductionReport", "reproduce"]
