"""Control laws written as users write them, for tests/test_custom_law.py (issue 22)."""

import math


def consensus_twin(p, t, x, v, a, gap, v_ahead, pred, leader):
    """The seed's eq. (13) on a predecessor graph (weights 1): a jerk command."""
    xp, vp, ap = pred
    return -(p.kx * (x - xp + p.slot) + p.kv * (v - vp) + p.ka * (a - ap))


def acc_twin(p, t, x, v, a, gap, v_ahead, pred, leader):
    """Rajamani's eq. (6.18) ACC: a desired acceleration."""
    return -(v - v_ahead + p.lam * (p.r + p.h * v - gap)) / p.h


def pd_law(p, t, x, v, a, gap, v_ahead, pred, leader):
    """Constant-time-headway PD without communication (closed-form string transfer)."""
    return p.kp * (gap - p.r - p.h * v) + p.kd * (v_ahead - v - p.h * a)


def tanh_pd_law(p, t, x, v, a, gap, v_ahead, pred, leader):
    """:func:`pd_law` with a saturating spacing term (slope kp at zero error)."""
    return p.amax * math.tanh(p.kp * (gap - p.r - p.h * v) / p.amax) + p.kd * (
        v_ahead - v - p.h * a)


def nan_after_one_second(p, t, x, v, a, gap, v_ahead, pred, leader):
    """Fine at t = 0 (the check at loading), NaN from t = 1 s on."""
    if t > 1.0:
        return math.nan
    return p.kp * (gap - p.r - p.h * v)


def uses_a_dict(p, t, x, v, a, gap, v_ahead, pred, leader):
    gains = {"kp": p.kp}
    return gains["kp"] * (gap - 20.0)


def eight_arguments(p, t, x, v, a, gap, v_ahead, pred):
    return 0.0


def reads_missing(p, t, x, v, a, gap, v_ahead, pred, leader):
    return p.kp * (gap - p.r)


def returns_text(p, t, x, v, a, gap, v_ahead, pred, leader):
    return "fast"


def raises_after_one_second(p, t, x, v, a, gap, v_ahead, pred, leader):
    """Fine at t = 0 (the check at loading), an exception from t = 1 s on."""
    if t > 1.0:
        raise RuntimeError("boom")
    return p.kp * (gap - p.r - p.h * v)


def exits_when_called(p, t, x, v, a, gap, v_ahead, pred, leader):
    """Ends the process (a law must not: it is reported as an error at loading)."""
    import sys
    sys.exit(0)


def speed_only(p, t, x, v, a, gap, v_ahead, pred, leader):
    """No position feedback: every set of gaps is an equilibrium (s = 0 a root at any delay)."""
    return p.kd * (v_ahead - v)
