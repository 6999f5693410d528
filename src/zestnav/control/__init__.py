"""Control stage of ZeST-Nav: the MPPI controller with ZeST's CVaR cost and speed conditioning."""

from zestnav.control.config import MPPIConfig
from zestnav.control.mppi import MPPI, ControlLimits, ControlResult, unicycle_rollout

__all__ = ["MPPI", "MPPIConfig", "ControlResult", "ControlLimits", "unicycle_rollout"]
