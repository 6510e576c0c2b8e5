"""Former home of the specs of the seed's future work, kept so that old imports still work.

Import these names from :mod:`platoonlab.scenarios` instead; each lives with its table in
:mod:`platoonlab.scenarios._tables`.
"""

from platoonlab.scenarios._seed_model import beyond_seed_features, require_seed_model
from platoonlab.scenarios._tables.actuator import ActuatorSpec
from platoonlab.scenarios._tables.communication import CommunicationSpec, LossSpec
from platoonlab.scenarios._tables.leader_profile import ReferenceSpeed, SpeedProfileSpec
from platoonlab.scenarios._tables.sensors import SensorSpec
from platoonlab.scenarios._tables.topology import LinkFailureSpec, ScheduledTopology

__all__ = [
    "ActuatorSpec",
    "CommunicationSpec",
    "LinkFailureSpec",
    "LossSpec",
    "ReferenceSpeed",
    "ScheduledTopology",
    "SensorSpec",
    "SpeedProfileSpec",
    "beyond_seed_features",
    "require_seed_model",
]
