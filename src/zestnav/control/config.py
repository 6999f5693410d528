"""Configuration of the MPPI controller (DESIGN §6).

The paper ("Traversability-based Model Predictive Controller") gives the structure of the cost
(Eq. ``zest-optimization``: tracking ``Q``, action term ``J`` with the speed factor, terminal
``Q_N``, ``- W1 sum CVaR``) but no numbers for any weight, horizon or sample count; the
defaults below are therefore engineering choices (tuned on the synthetic tests and the
simulator), not ``paper(...)`` values. Only the *form* ``f(n) = clip(1 - exp((n0 - n) W2), 0, 1)``
is the paper's (with DESIGN's clip), and it is fixed, not a knob.
"""

from __future__ import annotations

from typing import Literal

from pydantic import NonNegativeFloat, PositiveFloat

from zestnav.config_base import ConfigModel, field

__all__ = ["MPPIConfig"]


class MPPIConfig(ConfigModel):
    """Sampling, horizon, limits and cost weights of the MPPI controller."""

    # --- sampling and horizon -------------------------------------------------------------
    num_samples: int = field(2000, "K, rollouts per control step", ge=1)
    horizon: int = field(50, "N, steps per rollout", ge=1)
    dt_s: float = field(0.05, "Rollout time step, seconds", gt=0)
    temperature: float = field(
        0.5, "lambda, softmax temperature of the MPPI weights exp(-(S_k - min S) / lambda)", gt=0
    )
    noise_sigma_v_mps: float = field(0.3, "Sigma: std of the forward-speed noise, m/s", gt=0)
    noise_sigma_omega_radps: float = field(0.8, "Sigma: std of the yaw-rate noise, rad/s", gt=0)
    info_gamma: float = field(
        0.0,
        "Weight of MPPI's information-theoretic control term gamma * u_nom^T Sigma^-1 eps "
        "(as Nav2's gamma); 0 disables it",
        ge=0,
    )
    warm_start: bool = field(
        True, "Shift the optimal sequence by one step and use it as the next nominal sequence"
    )
    call_period_s: PositiveFloat | None = field(
        None,
        "Time between step() calls; the warm start is shifted by max(1, round(call_period_s / "
        "dt_s)) steps. None = dt_s (one step)",
    )
    parallel: bool = field(
        False, "Score the K samples with numba prange (multi-core); results are identical"
    )

    # --- limits (None = read from RobotConfig) ---------------------------------------------
    v_min_mps: float = field(0.0, "Lowest forward speed command, m/s (0 = never reverse)", le=0)
    v_max_mps: PositiveFloat | None = field(
        None, "Highest forward speed command, m/s; None = robot.max_speed_mps"
    )
    omega_max_radps: PositiveFloat | None = field(
        None, "Highest |yaw rate| command, rad/s; None = robot.max_yaw_rate_radps"
    )
    accel_max_mps2: float = field(1.5, "Rate limit on v: |dv/dt|, m/s^2", gt=0)
    alpha_max_radps2: float = field(6.0, "Rate limit on omega: |domega/dt|, rad/s^2", gt=0)

    # --- cost weights (DESIGN §6) -----------------------------------------------------------
    q: tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat] = field(
        (4.0, 4.0, 0.3), "Q: diagonal tracking weights on (x, y, psi) errors per step"
    )
    q_terminal: tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat] = field(
        (20.0, 20.0, 1.0), "Q_N: diagonal terminal weights on (x, y, psi) errors"
    )
    r: tuple[NonNegativeFloat, NonNegativeFloat] = field(
        (8.0, 0.2), "R: diagonal weights of the action term J on (v, omega) deviations"
    )
    action_norm: Literal["squared", "plain"] = field(
        "squared",
        "J_i = ||u_i - u_i^r f(n_i)||^2_R ('squared', default) or the paper's unsquared "
        "sqrt((.)^T R (.)) ('plain')",
    )
    w1: float = field(1.0, "W1: weight of the CVaR reward -W1 * sum_i CVaR_fp(x_i)", ge=0)
    w2: float = field(0.5, "W2: rate of the speed factor f(n) = clip(1 - exp((n0 - n) W2), 0, 1)", gt=0)
    n0: float = field(
        -1.0,
        "n0: count at which f(n) reaches 0; below it the robot is told to stop. The default "
        "-1 gives f(0) = 0.39 on unknown ground (slow, not stopped)",
    )
    lethal_penalty: float = field(
        1.0e4, "Cost added per predicted state whose footprint touches a lethal cell or leaves the map", ge=0
    )
    lethal_overlap_gain: float = field(
        0.0,
        "Graded lethal cost: a lethal state costs lethal_penalty * (1 + gain * s), s the share of its "
        "footprint cells that are lethal or outside the map. 0 = the binary penalty; > 0 still steers "
        "(out of the overlap) when every sample starts on lethal cells",
        ge=0,
    )
    ignore_start_lethal: bool = field(
        False,
        "The lethal cells a turn in place at the current position covers (the footprint at every heading) "
        "do not count for this step's rollouts (as the collision monitor, the robot may back out of, or "
        "turn within, what it already touches; a lethal cell a rollout covers beyond them still costs "
        "lethal_penalty). False = the paper's rule: a robot whose footprint overlaps a lethal cell makes "
        "every sample lethal, and MPPI cannot tell backing out from driving on",
    )

    # --- reference ------------------------------------------------------------------------
    reference_speed_mps: float = field(
        0.6, "Reference speed along the planner's path, m/s (capped at the speed limit)", gt=0
    )
    condition_reference_speed: bool = field(
        True,
        "Advance the reference states at reference_speed * f(n) of the path's footprint count, "
        "so tracking does not fight the speed conditioning",
    )
    heading_reference: Literal["tangent", "path"] = field(
        "tangent", "Reference heading: the path's direction of travel ('tangent') or its psi column ('path')"
    )
    goal_tolerance_m: float = field(
        0.1,
        "Within this distance of the path's end the command brakes to (0, 0) at the rate limits "
        "(MPPI's clamped noise would otherwise creep on); 0 disables",
        ge=0,
    )
