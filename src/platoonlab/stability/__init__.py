"""Delay-stability analysis of platoons: exact margins, LMI certificates, string stability.

References
----------
Yang, Tang, Yan, Zhu, "Consensus based control algorithm for nonlinear vehicle platoons in
the presence of time delay", IJCAS 17 (2019). Breda, Maset, Vermiglio, SIAM J. Sci. Comput.
27 (2005). Chen, Gu, Nett, Systems & Control Letters 26 (1995). Seuret & Gouaisbaut,
Automatica 49 (2013) and Systems & Control Letters 81 (2015). Park, Ko, Jeong, Automatica 47
(2011).
"""

from platoonlab.stability._abscissa import SpectralAbscissa, spectral_abscissa
from platoonlab.stability._certificate import Coverage, PlatoonCertificate, certify_platoon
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
from platoonlab.stability._scenario_certificate import ScenarioCertificate, certify_scenario
from platoonlab.stability._scenario_delay import delay_bounds
from platoonlab.stability._spectral import CharacteristicRoots, rightmost_roots
from platoonlab.stability._string import (
    StringInstabilityWarning,
    StringStability,
    string_gain,
    string_stability,
)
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

__all__ = [
    "CRITERIA",
    "CharacteristicRoots",
    "CommonCertificate",
    "Coverage",
    "DelayMargin",
    "DelaySystem",
    "DwellTimeBound",
    "LinkFailure",
    "LmiResult",
    "MaxDelayResult",
    "PlatoonCertificate",
    "SampledOffset",
    "ScenarioCertificate",
    "SpectralAbscissa",
    "StringInstabilityWarning",
    "StringStability",
    "SwitchingCertificate",
    "SwitchingMode",
    "Theorem1Result",
    "Theorem2Result",
    "certify_platoon",
    "certify_scenario",
    "certify_switching",
    "closed_form_eigenvalues",
    "common_lyapunov",
    "common_max_delay",
    "delay_bounds",
    "dwell_time_bound",
    "factorised_delay_margin",
    "h_eigenvalues",
    "mean_age",
    "modal_max_delay",
    "mode_delay_margins",
    "mode_matrices",
    "platoon_matrices",
    "rightmost_roots",
    "sampled_offset",
    "single_link_failures",
    "spectral_abscissa",
    "steady_offset",
    "string_gain",
    "string_stability",
    "theorem1_bound",
    "theorem1_tau",
    "theorem2_platoon",
]
