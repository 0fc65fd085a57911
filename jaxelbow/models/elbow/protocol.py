"""The load protocol of the jerk-loading test (docs/model.md §1, §3): what hangs where, and when.

A :class:`Protocol` is fixed configuration (hashable, a static argument of the jitted simulator):
scenario code stays out of the physics. It is validated on construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ...errors import InputError

__all__ = ["Protocol", "JERK_MODES"]

#: "attached": the 3 kg mass is attached to the wrist at the cut (adds weight and inertia, default);
#: "force_step": only its weight acts (no added inertia).
JERK_MODES = ("attached", "force_step")


def _close_to_integer(x: float, tol: float = 1e-6) -> bool:
    return abs(x - round(x)) <= tol * max(1.0, abs(x))


@dataclass(frozen=True)
class Protocol:
    """Loads, timing and numerics of one simulated test (SI units).

    static_mass: mass held in the hand at the grip point for the whole test [kg] (5 kgf)
    jerk_mass: mass hung from the wrist, acting from ``cut_time`` on [kg] (3 kgf)
    cut_time: when the carrying string is cut [s]
    jerk_mode: "attached" (weight and inertia) or "force_step" (weight only)
    duration: simulated time after t = 0 [s]
    dt: integration step [s]; must divide ``output_dt``
    output_dt: spacing of the returned samples [s]; must divide ``duration``
    max_latency: longest reflex latency the delay buffer holds [s] (sets its length)
    gravity: g [m/s^2]
    damping_blend: ω_s of the smooth damping switch c(ω) = c_ext + (c_flex − c_ext) σ(ω/ω_s)
        [rad/s]; 0 gives the hard switch
    """

    static_mass: float = 5.0
    jerk_mass: float = 3.0
    cut_time: float = 0.0
    jerk_mode: str = "attached"
    duration: float = 1.0
    dt: float = 1e-3
    output_dt: float = 1e-3
    max_latency: float = 0.2
    gravity: float = 9.81
    damping_blend: float = 1e-3

    def __post_init__(self):
        for name in ("static_mass", "jerk_mass", "cut_time", "max_latency", "damping_blend"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"protocol {name}={v!r} must be a finite number >= 0")
        for name in ("duration", "dt", "output_dt", "gravity"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise InputError(f"protocol {name}={v!r} must be a finite number > 0")
        if self.jerk_mode not in JERK_MODES:
            raise InputError(f"protocol jerk_mode={self.jerk_mode!r}; valid: {', '.join(JERK_MODES)}")
        if self.dt > self.output_dt or not _close_to_integer(self.output_dt / self.dt):
            raise InputError(f"protocol dt={self.dt!r} s does not divide output_dt={self.output_dt!r} s")
        if not _close_to_integer(self.duration / self.output_dt):
            raise InputError(f"protocol output_dt={self.output_dt!r} s does not divide duration={self.duration!r} s")
        if self.cut_time >= self.duration:
            raise InputError(f"protocol cut_time={self.cut_time!r} s must be before the end (duration={self.duration!r} s)")
        if self.max_latency >= self.duration:
            raise InputError(
                f"protocol max_latency={self.max_latency!r} s must be shorter than the record (duration={self.duration!r} s); "
                "for a short record set max_latency too (it sizes the delay buffer; default 0.2 s)"
            )

    @property
    def substeps(self) -> int:
        """Integration steps per output sample."""
        return int(round(self.output_dt / self.dt))

    @property
    def n_outputs(self) -> int:
        """Number of output samples, t = 0 included."""
        return int(round(self.duration / self.output_dt)) + 1

    @property
    def buffer_length(self) -> int:
        """Rows of the delay line: lags 0 … ceil(max_latency/dt) + 1 (interpolation needs the next)."""
        from ...control import delay_length  # deferred: jaxelbow.control imports JAX; the CLI reads protocols first

        return delay_length(self.max_latency, self.dt)

    def load_on(self, t):
        """The load schedule: 1 where the jerk mass acts at time ``t`` (from the cut on), else 0.

        ``t`` is a step time n·dt; the half-step margin makes a cut on the grid act from that step.
        """
        return t >= self.cut_time - 0.5 * self.dt

    def replace(self, **changes) -> "Protocol":
        unknown = [k for k in changes if k not in self.__dataclass_fields__]
        if unknown:
            raise InputError(f"unknown protocol field {unknown[0]!r}; valid: {', '.join(self.__dataclass_fields__)}")
        return replace(self, **changes)
