"""``platoonlab reproduce``: the seed's experiments, figures and claims, checked."""

from platoonlab.reproduce._run import ClaimRow, Discrepancy, ReproductionReport, reproduce

__all__ = ["ClaimRow", "Discrepancy", "ReproductionReport", "reproduce"]
