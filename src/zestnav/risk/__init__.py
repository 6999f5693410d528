"""Risk stage of ZeST-Nav: lower-tail VaR / CVaR of the NIG posterior (DESIGN §4).

Public API: :func:`cvar`, :func:`var` (``method="exact"`` with scipy or ``"fast"`` with a
cached spline table and a fused numba kernel), :func:`scale`, :func:`cvar_from_config`,
:func:`var_from_config`, :class:`RiskConfig`. Numba-callable scalar versions for other
kernels live in :mod:`zestnav.risk.fast` (``table``, ``fast_cvar_scalar``, ``fast_var_scalar``).
"""

from zestnav.risk.config import RiskConfig
from zestnav.risk.tail import cvar, cvar_from_config, scale, var, var_from_config

__all__ = ["RiskConfig", "cvar", "var", "scale", "cvar_from_config", "var_from_config"]
