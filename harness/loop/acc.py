"""Adaptive cruise control: lead selection in the predicted ego path and a constant-time-gap
controller with the ISO 15622 limits.

Limits (ISO 15622:2018, Intelligent transport systems - Adaptive cruise control systems -
Performance requirements and test procedures, clause on control strategy, as commonly cited):

=================================  ==============  ==============  ==========================
quantity                           v <= 5 m/s      v >= 20 m/s     between
=================================  ==============  ==============  ==========================
max automatic deceleration         5.0 m/s^2       3.5 m/s^2       linear in v
max automatic acceleration         4.0 m/s^2       2.0 m/s^2       linear in v
max jerk (rate of deceleration)    5.0 m/s^3       2.5 m/s^3       linear in v
=================================  ==============  ==============  ==========================

The standard averages deceleration over 2 s and jerk over 1 s; this controller enforces the
limits instantaneously, which is stricter. Time gaps: ISO 15622 requires tau_min >= 0.8 s and
at least one selectable gap in [1.5, 2.2] s; the default is 1.8 s.

Control law (constant time gap, e.g. Milanes & Shladover 2014 for the structure):

    gap_error  = gap - (d0 + tau v)
    a_follow   = K_GAP gap_error + K_REL (v_lead - v)
    a_cruise   = K_SPEED (v_set - v)
    a_demand   = min(a_cruise, a_follow)            (a_follow only with a lead)
    a_cmd      = jerk-limited clamp of a_demand to [-a_dec_max(v), a_acc_max(v)]

A takeover request (TOR) is raised when a_demand < -a_dec_max(v): the situation needs more
braking than ACC may command. Requests are counted on their rising edge.

Lead selection. The predicted ego path is the circular arc of curvature kappa = yaw_rate / v
(straight when v < 1 m/s): y_path(x) = kappa x^2 / 2. A target is in path when
|y - y_path(x)| is below the corridor half-width. Hysteresis against flicker: the current lead
stays selected while it is inside the wider *exit* corridor; a new candidate must be inside the
narrower *enter* corridor for ``enter_frames`` consecutive frames before it is selected.

Stationary targets (``LeadSelectorConfig.stationary_leads``). With ``"all"`` (the default) any
confirmed track in path may be the lead, stationary or not. With ``"moved"`` a track is a
candidate only once it has been seen moving: its over-ground speed along the ego's heading at
or above max(``moving_speed_mps``, 0.06 v_ego) for ``moving_frames`` frames in a row. The
speed-proportional part covers the one way a stationary return looks moving: a track on the
merged angle of two stationary returns abreast (the two rails at ±θ, seen near 0°) projects
the range rate -v_ego cos θ onto the wrong azimuth and reads an over-ground speed of
v_ego (1 - cos θ), up to 0.055 v_ego inside the ±19° field of view. A track that replaces a
moved one (an ID switch of a lead at a standstill) inherits its "moved" when it is born where
the vanished track would be (4 m along, 2 m across, within 1 s, at constant relative speed),
so a lead that brakes to a stop stays a lead across a re-birth. A return that never moved (a
guardrail, a sign, the rails' merged angle) is not followed, and neither is a car first seen
stopped (the revealed car of ``cut-out-v1``, ``stationary-obstacle-v1``) or a lead first
acquired below the threshold (10.8 km/h at the defaults) until it exceeds it. ISO 15622:2018
allows this (clause 1, Scope: the system is not required to react to stationary or slow
moving objects); what a given production ACC does depends on its speed range and sensors.
The longitudinal speed alone decides, because a clutter track's lateral velocity is not
physical (tracks on the rails' merged angle were seen at v_y = 8 m/s with v_x = 0.4 m/s).
The oracle follows the true lead whatever this rule says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from radar.errors import check_choice, check_int, check_real
from tracker.config import MERGED_ANGLE_SPEED_FRACTION  # the same bound, for a track

__all__ = [
    "LeadCandidate",
    "AccConfig",
    "LeadSelectorConfig",
    "LeadSelector",
    "STATIONARY_LEADS",
    "AccCommand",
    "ConstantTimeGapAcc",
    "AccController",
    "iso15622_limits",
]

V_LOW_MPS = 5.0  # [m/s] ISO 15622 low-speed corner
V_HIGH_MPS = 20.0  # [m/s] ISO 15622 high-speed corner
DECEL_LIMIT_LOW_MPS2 = 5.0  # [m/s^2]
DECEL_LIMIT_HIGH_MPS2 = 3.5  # [m/s^2]
ACCEL_LIMIT_LOW_MPS2 = 4.0  # [m/s^2]
ACCEL_LIMIT_HIGH_MPS2 = 2.0  # [m/s^2]
JERK_LIMIT_LOW_MPS3 = 5.0  # [m/s^3]
JERK_LIMIT_HIGH_MPS3 = 2.5  # [m/s^3]
STATIONARY_LEADS = ("all", "moved")  # LeadSelectorConfig.stationary_leads
INHERIT_WINDOW_S = 1.0  # [s] a re-born track inherits "moved" from a track gone this recently
INHERIT_ALONG_M = 4.0  # [m] ... born this close to where it would be, along the heading
INHERIT_ACROSS_M = 2.0  # [m] ... and across it (about a lane's half width)


def iso15622_limits(speed_mps: float) -> tuple[float, float, float]:
    """(max deceleration [m/s^2] > 0, max acceleration [m/s^2], max jerk [m/s^3]) at a speed,
    linear between 5 and 20 m/s."""
    f = min(max((speed_mps - V_LOW_MPS) / (V_HIGH_MPS - V_LOW_MPS), 0.0), 1.0)
    return (DECEL_LIMIT_LOW_MPS2 + f * (DECEL_LIMIT_HIGH_MPS2 - DECEL_LIMIT_LOW_MPS2),
            ACCEL_LIMIT_LOW_MPS2 + f * (ACCEL_LIMIT_HIGH_MPS2 - ACCEL_LIMIT_LOW_MPS2),
            JERK_LIMIT_LOW_MPS3 + f * (JERK_LIMIT_HIGH_MPS3 - JERK_LIMIT_LOW_MPS3))


@dataclass(frozen=True, kw_only=True)
class LeadCandidate:
    """A target the ACC may follow: a confirmed track, or a true object for the oracle.

    ``x_m, y_m`` is the point nearest to the ego (a track's reflection point, a true car's
    rear face centre) in the ego frame with the origin at the radar; ``speed_mps`` its
    over-ground speed along the ego's heading.
    """

    target_id: int
    x_m: float
    y_m: float
    speed_mps: float


@dataclass(frozen=True, kw_only=True)
class LeadSelectorConfig:
    enter_half_width_m: float = 1.6  # [m] a 3.75-4 m lane less a margin for a 2 m wide car
    exit_half_width_m: float = 2.2  # [m] hysteresis: the lead is kept while inside this
    enter_frames: int = 3  # frames a new candidate must be in path before it is selected
    max_range_m: float = 200.0  # [m]
    stationary_leads: str = "all"  # "all" | "moved": see the module docstring
    # [m/s] 10.8 km/h: above the over-ground speed of the tracks on stationary returns seen in
    # extended+rails runs (0.0-0.5 m/s at the phantom-brake onsets of twin-adjacent seed 0,
    # straight road, ego 17-32 m/s); a lead slower than this is not acquired under "moved"
    moving_speed_mps: float = 3.0
    moving_frames: int = 5  # frames in a row at or above the threshold (0.25 s at 20 Hz)

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_choice(owner, "stationary_leads", self.stationary_leads, STATIONARY_LEADS)
        check_real(owner, "moving_speed_mps", self.moving_speed_mps, low=0.1, high=30.0)
        check_int(owner, "moving_frames", self.moving_frames, minimum=1, maximum=100)
        check_real(owner, "enter_half_width_m", self.enter_half_width_m, low=0.1, high=5.0)
        check_real(owner, "exit_half_width_m", self.exit_half_width_m,
                   low=self.enter_half_width_m, high=6.0)
        check_int(owner, "enter_frames", self.enter_frames, minimum=1, maximum=100)
        check_real(owner, "max_range_m", self.max_range_m, low=1.0)


def path_offset_m(x_m: np.ndarray | float, y_m: np.ndarray | float, speed_mps: float,
                  yaw_rate_radps: float) -> np.ndarray:
    """Lateral distance [m] of points from the predicted ego arc y = kappa x^2 / 2."""
    kappa = yaw_rate_radps / speed_mps if speed_mps > 1.0 else 0.0
    x = np.asarray(x_m, dtype=float)
    return np.asarray(y_m, dtype=float) - 0.5 * kappa * x * x


class LeadSelector:
    """Stateful lead selection with hysteresis; one instance per run."""

    def __init__(self, config: LeadSelectorConfig | None = None) -> None:
        self.config = config or LeadSelectorConfig()
        self._lead_id: int | None = None
        self._streak: dict[int, int] = {}
        # "moved" rule: ids seen moving (only grows; one selector per run, ids never reused),
        # frames in a row above the threshold, and each moved target's last sighting
        # (time [s], x [m], y [m], over-ground speed [m/s]) for re-born tracks to inherit
        self._moved: set[int] = set()
        self._fast_streak: dict[int, int] = {}
        self._moved_last: dict[int, tuple[float, float, float, float]] = {}

    def _inherits(self, c: LeadCandidate, present: set[int], ego_speed_mps: float,
                  time_s: float) -> bool:
        """Whether ``c`` is born where a vanished moved target would be now."""
        for target_id, (t, x, y, v) in self._moved_last.items():
            if target_id in present:
                continue
            x_now = x + (v - ego_speed_mps) * (time_s - t)  # constant relative speed
            if abs(c.x_m - x_now) <= INHERIT_ALONG_M and abs(c.y_m - y) <= INHERIT_ACROSS_M:
                return True
        return False

    def _update_moved(self, candidates: tuple[LeadCandidate, ...], ego_speed_mps: float,
                      time_s: float | None) -> None:
        cfg = self.config
        threshold = max(cfg.moving_speed_mps, MERGED_ANGLE_SPEED_FRACTION * ego_speed_mps)
        self._fast_streak = {c.target_id: self._fast_streak.get(c.target_id, 0) + 1
                             for c in candidates if c.speed_mps >= threshold}
        present = {c.target_id for c in candidates}
        for c in candidates:
            if c.target_id not in self._moved and (
                    self._fast_streak.get(c.target_id, 0) >= cfg.moving_frames
                    or (time_s is not None
                        and self._inherits(c, present, ego_speed_mps, time_s))):
                self._moved.add(c.target_id)
        if time_s is not None:
            self._moved_last.update({c.target_id: (time_s, c.x_m, c.y_m, c.speed_mps)
                                     for c in candidates if c.target_id in self._moved})
            self._moved_last = {i: last for i, last in self._moved_last.items()
                                if time_s - last[0] <= INHERIT_WINDOW_S}

    def select(self, candidates: tuple[LeadCandidate, ...], *, speed_mps: float,
               yaw_rate_radps: float, time_s: float | None = None) -> LeadCandidate | None:
        """The lead among ``candidates`` (ego frame), or None. ``time_s`` [s]: the frame's
        time, which lets a re-born track inherit "moved" (without it, it does not)."""
        cfg = self.config
        ahead = [c for c in candidates if 0.0 < c.x_m <= cfg.max_range_m]
        if cfg.stationary_leads == "moved":
            self._update_moved(candidates, speed_mps, time_s)
            ahead = [c for c in ahead if c.target_id in self._moved]
        offsets = {c.target_id: abs(float(path_offset_m(c.x_m, c.y_m, speed_mps,
                                                        yaw_rate_radps))) for c in ahead}
        entering = [c for c in ahead if offsets[c.target_id] < cfg.enter_half_width_m]
        self._streak = {c.target_id: self._streak.get(c.target_id, 0) + 1 for c in entering}
        eligible = [c for c in entering if self._streak[c.target_id] >= cfg.enter_frames]
        current = next((c for c in ahead if c.target_id == self._lead_id
                        and offsets[c.target_id] < cfg.exit_half_width_m), None)
        # A closer eligible candidate takes over (a cut-in); otherwise keep the current lead.
        best = min(eligible, key=lambda c: c.x_m, default=None)
        if current is not None and (best is None or best.x_m >= current.x_m):
            chosen = current
        else:
            chosen = best
        self._lead_id = chosen.target_id if chosen is not None else None
        return chosen


@dataclass(frozen=True, kw_only=True)
class AccConfig:
    set_speed_mps: float = 30.0  # [m/s]
    time_gap_s: float = 1.8  # [s] tau
    standstill_gap_m: float = 5.0  # [m] d0, bumper to bumper at rest
    k_gap: float = 0.25  # [1/s^2] gap-error gain
    k_rel: float = 0.8  # [1/s] relative-speed gain
    k_speed: float = 0.4  # [1/s] cruise speed gain
    dt_s: float = 0.05  # [s] control period (20 Hz)

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_real(owner, "set_speed_mps", self.set_speed_mps, low=0.0, high=70.0)
        check_real(owner, "time_gap_s", self.time_gap_s, low=0.8, high=4.0)
        check_real(owner, "standstill_gap_m", self.standstill_gap_m, low=0.5, high=30.0)
        check_real(owner, "k_gap", self.k_gap, low=0.0, high=5.0, low_open=True)
        check_real(owner, "k_rel", self.k_rel, low=0.0, high=10.0, low_open=True)
        check_real(owner, "k_speed", self.k_speed, low=0.0, high=10.0, low_open=True)
        check_real(owner, "dt_s", self.dt_s, low=0.0, high=1.0, low_open=True)


@dataclass(frozen=True, kw_only=True)
class AccCommand:
    accel_mps2: float  # [m/s^2] what the ACC commands, after limits
    demand_mps2: float  # [m/s^2] what the law asks for, before limits
    bounded_demand_mps2: float  # [m/s^2] the demand inside the ISO limits, no jerk memory
    lead_id: int | None
    gap_m: float  # [m] NaN without a lead
    takeover_request: bool  # demand beyond the deceleration limit


class AccController(Protocol):
    """Pipeline stage: ego state + lead -> acceleration command."""

    def command(self, *, speed_mps: float, previous_accel_mps2: float,
                lead: LeadCandidate | None) -> AccCommand: ...


class ConstantTimeGapAcc:
    """The constant-time-gap law with ISO 15622 limits. Stateless: the caller passes the
    previous command (for the jerk limit), so the oracle can be evaluated on the same state."""

    def __init__(self, config: AccConfig | None = None) -> None:
        self.config = config or AccConfig()

    def command(self, *, speed_mps: float, previous_accel_mps2: float,
                lead: LeadCandidate | None) -> AccCommand:
        cfg = self.config
        v = max(speed_mps, 0.0)
        demand = cfg.k_speed * (cfg.set_speed_mps - v)
        gap = math.nan
        if lead is not None:
            gap = lead.x_m
            gap_error = gap - (cfg.standstill_gap_m + cfg.time_gap_s * v)
            demand = min(demand, cfg.k_gap * gap_error + cfg.k_rel * (lead.speed_mps - v))
        decel_max, accel_max, jerk_max = iso15622_limits(v)
        bounded = min(max(demand, -decel_max), accel_max)
        step = jerk_max * cfg.dt_s
        limited = min(max(bounded, previous_accel_mps2 - step), previous_accel_mps2 + step)
        return AccCommand(accel_mps2=float(limited), demand_mps2=float(demand),
                          bounded_demand_mps2=float(bounded),
                          lead_id=None if lead is None else lead.target_id, gap_m=float(gap),
                          takeover_request=bool(demand < -decel_max))
