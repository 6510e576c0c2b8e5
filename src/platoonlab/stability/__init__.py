"""Delay-stability analysis of platoons: exact margins, LMI certificates, string stability.

References
----------
Yang, Tang, Yan, Zhu, "Consensus based control algorithm for nonlinear vehicle platoons in
the presence of time delay", IJCAS 17 (2019). Breda, Maset, Vermiglio, SIAM J. Sci. Comput.
27 (2005). Chen, Gu, Nett, Systems & Control Letters 26 (1995). Seuret & Gouaisbaut,
Automatica 49 (2013) and Systems & Control Letters 81 (2015). Park, Ko, Jeong, Automatica 47
(2011).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from platoonlab._lazy import lazy_exports

if TYPE_CHECKING:
    from platoonlab.stability._abscissa import SpectralAbscissa, spectral_abscissa
    from platoonlab.stability._beta_curves import BetaCurvesJob, beta_curves
    from platoonlab.stability._certificate import (
        Coverage,
        PlatoonCertificate,
        certify_platoon,
        platoon_margin,
    )
    from platoonlab.stability._classic import (
        ClassicCertificate,
        HeadwayBound,
        StringPeak,
        certify_classic,
        classic_stable,
        min_string_stable_headway,
        string_peak,
    )
    from platoonlab.stability._classic_loop import ClassicLoop, LeaderModel, error_response
    from platoonlab.stability._classic_margin import ClassicMargin, classic_margin, rhp_count
    from platoonlab.stability._custom import (
        CustomCertificate,
        certify_custom,
        custom_loop,
        linearise_custom,
    )
    from platoonlab.stability._custom_loop import Linearisation
    from platoonlab.stability._interchange import ControlModels, control_models
    from platoonlab.stability._intervals import StabilityIntervals
    from platoonlab.stability._linearised import classic_loop, linear_loop
    from platoonlab.stability._lmi import CRITERIA, LmiResult, MaxDelayResult
    from platoonlab.stability._margin import (
        DelayMargin,
        closed_form_eigenvalues,
        factorised_delay_margin,
        h_eigenvalues,
        mode_delay_margins,
    )
    from platoonlab.stability._matrices import mode_matrices, platoon_matrices
    from platoonlab.stability._modal import modal_max_delay
    from platoonlab.stability._offset import SampledOffset, mean_age, sampled_offset, steady_offset
    from platoonlab.stability._sampled import SampledCertificate, burst_probability, certify_sampled
    from platoonlab.stability._scenario_certificate import (
        ScenarioCertificate,
        certify,
        certify_scenario,
    )
    from platoonlab.stability._scenario_delay import delay_bounds
    from platoonlab.stability._scenario_measures import (
        delay_free_decay_rate,
        scenario_decay_rate,
        scenario_margin,
        scenario_string_stability,
        scenario_tv_delay,
    )
    from platoonlab.stability._scenario_model import scenario_gains, seed_model_reason
    from platoonlab.stability._spectral import CharacteristicRoots, rightmost_roots
    from platoonlab.stability._string import (
        StringInstabilityWarning,
        StringStability,
        string_gain,
        string_stability,
    )
    from platoonlab.stability._string_response import StringResponse, string_response
    from platoonlab.stability._switching import (
        CommonCertificate,
        DwellTimeBound,
        LinkFailure,
        SwitchingCertificate,
        SwitchingMode,
        certify_switching,
        common_lyapunov,
        common_max_delay,
        dwell_time_bound,
        single_link_failures,
    )
    from platoonlab.stability._system import DelaySystem
    from platoonlab.stability._theorem1 import Theorem1Result, theorem1_bound, theorem1_tau
    from platoonlab.stability._theorem2 import Theorem2Result, theorem2_platoon

_LAZY = {
    "SpectralAbscissa": "platoonlab.stability._abscissa",
    "spectral_abscissa": "platoonlab.stability._abscissa",
    "Coverage": "platoonlab.stability._certificate",
    "PlatoonCertificate": "platoonlab.stability._certificate",
    "certify_platoon": "platoonlab.stability._certificate",
    "platoon_margin": "platoonlab.stability._certificate",
    "ClassicCertificate": "platoonlab.stability._classic",
    "HeadwayBound": "platoonlab.stability._classic",
    "StringPeak": "platoonlab.stability._classic",
    "certify_classic": "platoonlab.stability._classic",
    "classic_stable": "platoonlab.stability._classic",
    "min_string_stable_headway": "platoonlab.stability._classic",
    "string_peak": "platoonlab.stability._classic",
    "ClassicLoop": "platoonlab.stability._classic_loop",
    "LeaderModel": "platoonlab.stability._classic_loop",
    "error_response": "platoonlab.stability._classic_loop",
    "ClassicMargin": "platoonlab.stability._classic_margin",
    "classic_margin": "platoonlab.stability._classic_margin",
    "rhp_count": "platoonlab.stability._classic_margin",
    "CustomCertificate": "platoonlab.stability._custom",
    "certify_custom": "platoonlab.stability._custom",
    "custom_loop": "platoonlab.stability._custom",
    "linearise_custom": "platoonlab.stability._custom",
    "Linearisation": "platoonlab.stability._custom_loop",
    "ControlModels": "platoonlab.stability._interchange",
    "control_models": "platoonlab.stability._interchange",
    "StabilityIntervals": "platoonlab.stability._intervals",
    "classic_loop": "platoonlab.stability._linearised",
    "linear_loop": "platoonlab.stability._linearised",
    "CRITERIA": "platoonlab.stability._lmi",
    "LmiResult": "platoonlab.stability._lmi",
    "MaxDelayResult": "platoonlab.stability._lmi",
    "DelayMargin": "platoonlab.stability._margin",
    "closed_form_eigenvalues": "platoonlab.stability._margin",
    "factorised_delay_margin": "platoonlab.stability._margin",
    "h_eigenvalues": "platoonlab.stability._margin",
    "mode_delay_margins": "platoonlab.stability._margin",
    "mode_matrices": "platoonlab.stability._matrices",
    "platoon_matrices": "platoonlab.stability._matrices",
    "modal_max_delay": "platoonlab.stability._modal",
    "BetaCurvesJob": "platoonlab.stability._beta_curves",
    "beta_curves": "platoonlab.stability._beta_curves",
    "SampledOffset": "platoonlab.stability._offset",
    "mean_age": "platoonlab.stability._offset",
    "sampled_offset": "platoonlab.stability._offset",
    "steady_offset": "platoonlab.stability._offset",
    "SampledCertificate": "platoonlab.stability._sampled",
    "burst_probability": "platoonlab.stability._sampled",
    "certify_sampled": "platoonlab.stability._sampled",
    "ScenarioCertificate": "platoonlab.stability._scenario_certificate",
    "certify": "platoonlab.stability._scenario_certificate",
    "certify_scenario": "platoonlab.stability._scenario_certificate",
    "seed_model_reason": "platoonlab.stability._scenario_model",
    "delay_bounds": "platoonlab.stability._scenario_delay",
    "delay_free_decay_rate": "platoonlab.stability._scenario_measures",
    "scenario_decay_rate": "platoonlab.stability._scenario_measures",
    "scenario_gains": "platoonlab.stability._scenario_model",
    "scenario_margin": "platoonlab.stability._scenario_measures",
    "scenario_string_stability": "platoonlab.stability._scenario_measures",
    "scenario_tv_delay": "platoonlab.stability._scenario_measures",
    "CharacteristicRoots": "platoonlab.stability._spectral",
    "rightmost_roots": "platoonlab.stability._spectral",
    "StringInstabilityWarning": "platoonlab.stability._string",
    "StringStability": "platoonlab.stability._string",
    "string_gain": "platoonlab.stability._string",
    "string_stability": "platoonlab.stability._string",
    "StringResponse": "platoonlab.stability._string_response",
    "string_response": "platoonlab.stability._string_response",
    "CommonCertificate": "platoonlab.stability._switching",
    "DwellTimeBound": "platoonlab.stability._switching",
    "LinkFailure": "platoonlab.stability._switching",
    "SwitchingCertificate": "platoonlab.stability._switching",
    "SwitchingMode": "platoonlab.stability._switching",
    "certify_switching": "platoonlab.stability._switching",
    "common_lyapunov": "platoonlab.stability._switching",
    "common_max_delay": "platoonlab.stability._switching",
    "dwell_time_bound": "platoonlab.stability._switching",
    "single_link_failures": "platoonlab.stability._switching",
    "DelaySystem": "platoonlab.stability._system",
    "Theorem1Result": "platoonlab.stability._theorem1",
    "theorem1_bound": "platoonlab.stability._theorem1",
    "theorem1_tau": "platoonlab.stability._theorem1",
    "Theorem2Result": "platoonlab.stability._theorem2",
    "theorem2_platoon": "platoonlab.stability._theorem2",
}
"""Public name → the module it is imported from on first use (a run that asks only for the
rightmost root loads no LMI module; cvxpy, about 0.6–0.8 s, :mod:`platoonlab.stability._cvxpy`,
is loaded by the first LMI program that goes through it: not the modal programs Clarabel
solves on their conic data, :mod:`platoonlab.stability._conic`)."""

__all__ = [
    "CRITERIA",
    "BetaCurvesJob",
    "CharacteristicRoots",
    "ClassicCertificate",
    "ClassicLoop",
    "ClassicMargin",
    "CommonCertificate",
    "ControlModels",
    "Coverage",
    "CustomCertificate",
    "DelayMargin",
    "DelaySystem",
    "DwellTimeBound",
    "HeadwayBound",
    "LeaderModel",
    "Linearisation",
    "LinkFailure",
    "LmiResult",
    "MaxDelayResult",
    "PlatoonCertificate",
    "SampledCertificate",
    "SampledOffset",
    "ScenarioCertificate",
    "SpectralAbscissa",
    "StabilityIntervals",
    "StringInstabilityWarning",
    "StringPeak",
    "StringResponse",
    "StringStability",
    "SwitchingCertificate",
    "SwitchingMode",
    "Theorem1Result",
    "Theorem2Result",
    "beta_curves",
    "burst_probability",
    "certify",
    "certify_classic",
    "certify_custom",
    "certify_platoon",
    "certify_sampled",
    "certify_scenario",
    "certify_switching",
    "classic_loop",
    "classic_margin",
    "classic_stable",
    "closed_form_eigenvalues",
    "common_lyapunov",
    "common_max_delay",
    "control_models",
    "custom_loop",
    "delay_bounds",
    "delay_free_decay_rate",
    "dwell_time_bound",
    "error_response",
    "factorised_delay_margin",
    "h_eigenvalues",
    "linear_loop",
    "linearise_custom",
    "mean_age",
    "min_string_stable_headway",
    "modal_max_delay",
    "mode_delay_margins",
    "mode_matrices",
    "platoon_margin",
    "platoon_matrices",
    "rhp_count",
    "rightmost_roots",
    "sampled_offset",
    "scenario_decay_rate",
    "scenario_gains",
    "scenario_margin",
    "scenario_string_stability",
    "scenario_tv_delay",
    "seed_model_reason",
    "single_link_failures",
    "spectral_abscissa",
    "steady_offset",
    "string_gain",
    "string_peak",
    "string_response",
    "string_stability",
    "theorem1_bound",
    "theorem1_tau",
    "theorem2_platoon",
]


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
