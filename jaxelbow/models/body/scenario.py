"""Loading scenarios of the whole-body occupant: vehicle pulses (TOML or CSV) and the elbow jerk test.

Frames and signs
----------------
- A vehicle pulse is given in the **SAE J211 vehicle frame**: x forward, y to the right, z down.
  ``ax_mps2`` < 0 is braking; ``ay_mps2`` > 0 is the vehicle accelerating to its right, which is the
  centripetal acceleration of a **right turn**.
- The body model runs in the MuJoCo world frame: **x forward, y to the left, z up**. J211 → model is a
  rotation of π about x: x stays, y and z change sign.
- The occupant, riding in the accelerating vehicle frame, feels the inertial (d'Alembert) field
  f = −a_vehicle. In model coordinates :func:`inertial_acceleration` returns
  (f_x, f_y, f_z) = (−ax, +ay, 0): braking (ax < 0) pushes the occupant forward (+x); a right turn
  (ay > 0) pushes it to the left (+y, outwards of the curve). Gravity is not part of it (the body
  model's own gravity, −9.81 m/s² along z, acts throughout, settling phase included), nor is vertical
  vehicle motion.
- A **yaw rate** (``yaw_rate_radps``, J211: about z down, so positive turns the nose to the right; in
  the model frame ω = (0, 0, −r)) makes the vehicle frame a rotating one: :func:`yaw_acceleration`
  adds, per body at position p and velocity v in that frame, the centrifugal −ω×(ω×p), Euler −ω̇×p
  and Coriolis −2ω×v accelerations. ``ax``/``ay`` are then the acceleration of the vehicle frame's
  origin, the seat's H-point (where the occupant model's origin lies): a pulse measured elsewhere, at
  the vehicle's centre of gravity for instance, has to be moved there first
  (a_H = a_CG + ω̇×r + ω×(ω×r), r from the CG to the H-point). The rate is interpolated linearly and
  ω̇ is the slope of each segment; before a user pulse's first sample the vehicle goes straight (rate
  0: a pulse's yaw rate must start from 0), after its last the rate holds (ω̇ = 0). Forces only: the
  rotating frame's torques about each segment's centre of mass (−I·ω̇ − ω×(I·ω)) are left out (below
  about 1 N·m for ω̇ = 2.5 rad/s²).

Scenario files (TOML, shipped in ``data/body/scenarios``; :func:`list_scenarios` names them)::

    name, description, kind = "vehicle" | "elbow-jerk",
    duration_s (after t = 0), settle_s (settling on the seat under gravity before t = 0; default 1.0), dt_s
    [pulse]        kind = "ramp-hold" | "sine" | "ramp-hold+sine"        (vehicle scenarios only)
                   ramp-hold: onset_s (0), ramp_s, ax_g (0), ay_g (0)    -- linear ramp, held to the end
                   sine:      sine_onset_s (0), period_s, cycles, ax_amp_g (0), ay_amp_g (0)
                              -- a·sin(2π(t − sine_onset_s)/period_s) for `cycles` periods, then 0
    [pretension]   enabled (false), lead_s (0.2), force_N                 (belt pre-tensioner, vehicle only)
    [elbow_jerk]   arm ("right"), elbow_flex_rad (π/2), shoulder_flex_rad (0), static_mass_kg (5),
                   jerk_mass_kg (3), jerk_time_s (0), jerk_mode ("attached")   (kind = "elbow-jerk" only)

Accelerations in files are in g (9.81 m/s², :data:`G`); inside the library everything is SI. Errors are
:class:`~jaxelbow.errors.InputError` naming the file and key (or line, for CSV pulses).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..._io import finite_number, number_value, read_csv_table
from ...errors import InputError
from ...resources import data_dir

__all__ = [
    "G", "MAX_ACCEL_G", "Pulse", "PulseSpec", "PretensionSpec", "ElbowJerkSpec", "Scenario", "SCENARIO_KINDS",
    "PULSE_KINDS", "scenarios_dir", "list_scenarios", "load_scenario", "parse_scenario", "pulse_from_scenario",
    "read_pulse_csv", "scenario_from_pulse", "inertial_acceleration", "j211_to_model", "ONSET_G",
]

#: The onset of a sampled pulse (for a pre-tensioner's lead): the first sample where the horizontal
#: acceleration reaches this [g] (choice: 0.05 g, above the noise of a logged vehicle signal).
ONSET_G = 0.05

#: Standard gravity used to convert the files' g to m/s² (the elbow model's g, docs/model.md §4).
G = 9.81
#: Largest |acceleration| accepted in a scenario or pulse file [g] (occupant loading, not crash pulses).
MAX_ACCEL_G = 50.0

SCENARIO_KINDS = ("vehicle", "elbow-jerk")
PULSE_KINDS = ("ramp-hold", "sine", "ramp-hold+sine")
ARMS = ("right", "left")
JERK_MODES = ("attached", "force_step")

_TOP_KEYS = {"name", "description", "kind", "duration_s", "settle_s", "dt_s", "pulse", "pretension", "elbow_jerk"}
_RAMP_KEYS = {"onset_s", "ramp_s", "ax_g", "ay_g"}
_SINE_KEYS = {"sine_onset_s", "period_s", "cycles", "ax_amp_g", "ay_amp_g"}
_PULSE_KEYS = {"ramp-hold": _RAMP_KEYS, "sine": _SINE_KEYS, "ramp-hold+sine": _RAMP_KEYS | _SINE_KEYS}
_PRETENSION_KEYS = {"enabled", "lead_s", "force_N"}
_JERK_KEYS = {"arm", "elbow_flex_rad", "shoulder_flex_rad", "static_mass_kg", "jerk_mass_kg", "jerk_time_s", "jerk_mode"}

#: |yaw rate| above this is refused (a car's yaw rate stays below about 1 rad/s; 10 is a spin) [rad/s]
MAX_YAW_RATE = 10.0


class Pulse(NamedTuple):
    """A sampled vehicle pulse in the J211 frame (SI). A pytree: it can be a jitted function's argument."""

    time_s: jnp.ndarray  # (n,) strictly increasing
    ax_mps2: jnp.ndarray  # (n,) forward acceleration of the vehicle; braking < 0
    ay_mps2: jnp.ndarray  # (n,) acceleration to the vehicle's right; right turn > 0
    yaw_rate_radps: jnp.ndarray | None = None  # (n,) [rad/s] about J211 z (nose right > 0), or None: no yaw


@dataclass(frozen=True)
class PulseSpec:
    """The analytic pulse of a vehicle scenario; accelerations in g, times in s (t = 0: the record's start)."""

    kind: str
    onset_s: float = 0.0
    ramp_s: float = 0.0
    ax_g: float = 0.0
    ay_g: float = 0.0
    sine_onset_s: float = 0.0
    period_s: float = 1.0
    cycles: float = 0.0
    ax_amp_g: float = 0.0
    ay_amp_g: float = 0.0


@dataclass(frozen=True)
class PretensionSpec:
    """Belt pre-tensioner option: fires ``lead_s`` before the pulse onset with belt force ``force_N``."""

    enabled: bool = False
    lead_s: float = 0.2
    force_N: float = 0.0


@dataclass(frozen=True)
class ElbowJerkSpec:
    """The elbow jerk test (docs/model.md §1, §3) set up on the whole body.

    Every joint is locked except the elbow of ``arm``; the upper arm hangs vertically
    (``shoulder_flex_rad`` = 0) and the forearm is horizontal (``elbow_flex_rad`` = π/2, absolute angle
    from full extension); ``static_mass_kg`` is held at the grip for the whole test and ``jerk_mass_kg``
    acts at the wrist from ``jerk_time_s`` on (``jerk_mode`` as in :class:`jaxelbow.models.elbow.protocol.Protocol`).
    """

    arm: str = "right"
    elbow_flex_rad: float = math.pi / 2
    shoulder_flex_rad: float = 0.0
    static_mass_kg: float = 5.0
    jerk_mass_kg: float = 3.0
    jerk_time_s: float = 0.0
    jerk_mode: str = "attached"

    @property
    def free_dof(self) -> str:
        """The one unlocked joint DOF (a :data:`jaxelbow.models.body.passive.DOF_NAMES` entry)."""
        return f"elbow_{self.arm[0]}_flex"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (SI; hashable, usable as a static argument)."""

    name: str
    kind: str
    duration_s: float
    dt_s: float
    settle_s: float = 1.0
    description: str = ""
    pulse: PulseSpec | None = None
    pretension: PretensionSpec = PretensionSpec()
    elbow_jerk: ElbowJerkSpec | None = None
    source: str = "<memory>"
    #: a sampled pulse instead of ``pulse`` (a user's CSV; :func:`scenario_from_pulse`): (time_s, ax_mps2,
    #: ay_mps2[, yaw_rate_radps]) tuples, J211, SI
    samples: tuple | None = None

    @property
    def has_motion(self) -> bool:
        """Whether the vehicle moves (an analytic or a sampled pulse)."""
        return self.pulse is not None or self.samples is not None

    @property
    def onset_s(self) -> float | None:
        """The pulse's onset: its analytic onset, or for a sampled pulse the time where |a| first
        reaches :data:`ONSET_G` (interpolated between samples; the last sample's time if it never
        does); None without vehicle motion."""
        if self.pulse is not None:
            return self.pulse.onset_s if "ramp" in self.pulse.kind else self.pulse.sine_onset_s
        if self.samples is not None:
            t, ax, ay = (np.asarray(x, float) for x in self.samples[:3])
            a, thr = np.hypot(ax, ay), ONSET_G * G
            over = np.flatnonzero(a >= thr)
            if not over.size:
                return float(t[-1])
            k = int(over[0])
            if k == 0:
                return float(t[0])
            return float(t[k - 1] + (thr - a[k - 1]) / (a[k] - a[k - 1]) * (t[k] - t[k - 1]))  # linear between samples
        return None

    @property
    def pretension_time_s(self) -> float | None:
        """When the pre-tensioner fires (pulse onset − lead), or None when it is off."""
        if not self.pretension.enabled or not self.has_motion:
            return None
        return self.onset_s - self.pretension.lead_s


# --------------------------------------------------------------------------- shipped files


def scenarios_dir() -> Path:
    """The shipped scenario folder, ``data/body/scenarios``."""

    return data_dir() / "body" / "scenarios"


def list_scenarios() -> tuple[str, ...]:
    """Names (file stems) of the shipped scenarios, sorted."""
    d = scenarios_dir()
    return tuple(sorted(p.stem for p in d.glob("*.toml"))) if d.is_dir() else ()


#: the record lengths a fit or a population study of a shipped vehicle scenario may ask for [s]
RECORD_RANGES = {"duration_s": (0.1, 5.0), "settle_s": (0.2, 5.0)}


def record_scenario(name: str, duration_s: float | None = None, settle_s: float | None = None) -> Scenario:
    """The shipped vehicle scenario ``name`` with its record (``duration_s``) and settling
    (``settle_s``) replaced where given (within :data:`RECORD_RANGES`): what a fit.json records."""

    sc = load_scenario(name)
    if sc.kind != "vehicle":
        raise InputError(f"scenario {name!r} is not a vehicle scenario")
    over = {}
    for key, v in (("duration_s", duration_s), ("settle_s", settle_s)):
        if v is not None:
            lo, hi = RECORD_RANGES[key]
            if not lo <= v <= hi:
                raise InputError(f"{key}={v!r}: must lie in [{lo:g}, {hi:g}] s")
            over[key] = float(v)
    return dataclasses.replace(sc, **over) if over else sc


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (``"braking"``, with or without ``.toml``) or a TOML file by path."""
    s = str(name_or_path)
    shipped = list_scenarios()
    stem = s.removesuffix(".toml")
    if "/" not in s and "\\" not in s and stem in shipped:
        path = scenarios_dir() / f"{stem}.toml"
    else:
        path = Path(s)
        if not path.is_file():
            raise InputError(f"no shipped scenario named {s!r} and no such file; shipped: {', '.join(shipped) or 'none'}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    return parse_scenario(data, source=str(path), default_name=path.stem)


# --------------------------------------------------------------------------- parsing


def _unknown(where: str, got, valid) -> None:
    bad = sorted(set(got) - set(valid))
    if bad:
        raise InputError(f"{where}: unknown key {bad[0]!r}; valid: {', '.join(sorted(valid))}")


def _number(where: str, v, *, lo: float | None = None, positive: bool = False) -> float:
    x = number_value(where, v)
    if positive and x <= 0:
        raise InputError(f"{where}={v!r} must be > 0")
    if lo is not None and x < lo:
        raise InputError(f"{where}={v!r} must be >= {lo:g}")
    return x


def _accel(where: str, v) -> float:
    x = _number(where, v)
    if abs(x) >= MAX_ACCEL_G:
        raise InputError(f"{where}={v!r} g is out of range (|a| < {MAX_ACCEL_G:g} g)")
    return x


def _choice(where: str, v, valid) -> str:
    if v not in valid:
        raise InputError(f"{where}={v!r}; valid: {', '.join(valid)}")
    return v


def _table(where: str, t) -> dict:
    if not isinstance(t, dict):
        raise InputError(f"{where} must be a table")
    return t


def _parse_pulse(src: str, t) -> PulseSpec:
    where = f"{src}: [pulse]"
    t = _table(where, t)
    kind = _choice(f"{where} kind", t.get("kind"), PULSE_KINDS)
    _unknown(where, t, _PULSE_KEYS[kind] | {"kind"})
    vals: dict = {"kind": kind}
    if "ramp" in kind:
        if "ramp_s" not in t:
            raise InputError(f"{where}: kind={kind!r} needs ramp_s (0 for a step)")
        vals["onset_s"] = _number(f"{where} onset_s", t.get("onset_s", 0.0), lo=0.0)
        vals["ramp_s"] = _number(f"{where} ramp_s", t["ramp_s"], lo=0.0)
        vals["ax_g"] = _accel(f"{where} ax_g", t.get("ax_g", 0.0))
        vals["ay_g"] = _accel(f"{where} ay_g", t.get("ay_g", 0.0))
        if vals["ax_g"] == 0 and vals["ay_g"] == 0:
            raise InputError(f"{where}: the ramp-hold needs a non-zero ax_g or ay_g")
    if "sine" in kind:
        for key in ("period_s", "cycles"):
            if key not in t:
                raise InputError(f"{where}: kind={kind!r} needs period_s and cycles")
        vals["sine_onset_s"] = _number(f"{where} sine_onset_s", t.get("sine_onset_s", 0.0), lo=0.0)
        vals["period_s"] = _number(f"{where} period_s", t["period_s"], positive=True)
        vals["cycles"] = _number(f"{where} cycles", t["cycles"], positive=True)
        vals["ax_amp_g"] = _accel(f"{where} ax_amp_g", t.get("ax_amp_g", 0.0))
        vals["ay_amp_g"] = _accel(f"{where} ay_amp_g", t.get("ay_amp_g", 0.0))
        if vals["ax_amp_g"] == 0 and vals["ay_amp_g"] == 0:
            raise InputError(f"{where}: the sine needs a non-zero ax_amp_g or ay_amp_g")
    spec = PulseSpec(**vals)
    peak_x = abs(spec.ax_g) + abs(spec.ax_amp_g)
    peak_y = abs(spec.ay_g) + abs(spec.ay_amp_g)
    if max(peak_x, peak_y) >= MAX_ACCEL_G:
        raise InputError(f"{where}: ramp-hold plus sine reach {max(peak_x, peak_y):g} g (|a| < {MAX_ACCEL_G:g} g)")
    return spec


def _parse_pretension(src: str, t) -> PretensionSpec:
    where = f"{src}: [pretension]"
    t = _table(where, t)
    _unknown(where, t, _PRETENSION_KEYS)
    enabled = t.get("enabled", False)
    if not isinstance(enabled, bool):
        raise InputError(f"{where} enabled={enabled!r} must be true or false")
    lead = _number(f"{where} lead_s", t.get("lead_s", 0.2), lo=0.0)
    if enabled and "force_N" not in t:
        raise InputError(f"{where}: enabled = true needs force_N")
    force = _number(f"{where} force_N", t.get("force_N", 0.0), lo=0.0)
    if force > 1e4:
        raise InputError(f"{where} force_N={force!r} is out of range (a pre-tensioner, at most 10 kN)")
    return PretensionSpec(enabled, lead, force)


def _parse_elbow_jerk(src: str, t) -> ElbowJerkSpec:
    where = f"{src}: [elbow_jerk]"
    t = _table(where, t)
    _unknown(where, t, _JERK_KEYS)
    d = ElbowJerkSpec()
    spec = ElbowJerkSpec(
        arm=_choice(f"{where} arm", t.get("arm", d.arm), ARMS),
        elbow_flex_rad=_number(f"{where} elbow_flex_rad", t.get("elbow_flex_rad", d.elbow_flex_rad)),
        shoulder_flex_rad=_number(f"{where} shoulder_flex_rad", t.get("shoulder_flex_rad", d.shoulder_flex_rad)),
        static_mass_kg=_number(f"{where} static_mass_kg", t.get("static_mass_kg", d.static_mass_kg), lo=0.0),
        jerk_mass_kg=_number(f"{where} jerk_mass_kg", t.get("jerk_mass_kg", d.jerk_mass_kg), lo=0.0),
        jerk_time_s=_number(f"{where} jerk_time_s", t.get("jerk_time_s", d.jerk_time_s), lo=0.0),
        jerk_mode=_choice(f"{where} jerk_mode", t.get("jerk_mode", d.jerk_mode), JERK_MODES),
    )
    if not 0.0 <= spec.elbow_flex_rad <= math.pi:
        raise InputError(f"{where} elbow_flex_rad={spec.elbow_flex_rad!r} must lie in [0, π]")
    if abs(spec.shoulder_flex_rad) > math.pi:
        raise InputError(f"{where} shoulder_flex_rad={spec.shoulder_flex_rad!r} must lie in [−π, π]")
    return spec


def parse_scenario(data: dict, *, source: str = "<memory>", default_name: str = "scenario") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML)."""
    src = source
    if not isinstance(data, dict):
        raise InputError(f"{src}: a scenario is a TOML table")
    _unknown(src, data, _TOP_KEYS)
    kind = _choice(f"{src}: kind", data.get("kind"), SCENARIO_KINDS)
    for key in ("duration_s", "dt_s"):
        if key not in data:
            raise InputError(f"{src}: {key} is required")
    duration = _number(f"{src}: duration_s", data["duration_s"], positive=True)
    dt = _number(f"{src}: dt_s", data["dt_s"], positive=True)
    if dt > duration:
        raise InputError(f"{src}: dt_s={dt!r} is longer than duration_s={duration!r}")
    settle = _number(f"{src}: settle_s", data.get("settle_s", 1.0), lo=0.0)
    name = data.get("name", default_name)
    description = data.get("description", "")
    if not isinstance(name, str) or not name:
        raise InputError(f"{src}: name={name!r} must be a non-empty string")
    if not isinstance(description, str):
        raise InputError(f"{src}: description={description!r} must be a string")
    pulse = pret = jerk = None
    if kind == "vehicle":
        if "elbow_jerk" in data:
            raise InputError(f"{src}: [elbow_jerk] belongs to kind = 'elbow-jerk', not {kind!r}")
        if "pulse" not in data:
            raise InputError(f"{src}: kind = 'vehicle' needs a [pulse] table (kind one of {', '.join(PULSE_KINDS)})")
        pulse = _parse_pulse(src, data["pulse"])
        onset = min(pulse.onset_s if "ramp" in pulse.kind else math.inf,
                    pulse.sine_onset_s if "sine" in pulse.kind else math.inf)
        if onset >= duration:
            raise InputError(f"{src}: the pulse starts at {onset!r} s, after the record ends (duration_s={duration!r})")
        pret = _parse_pretension(src, data.get("pretension", {}))
        if pret.enabled and pret.lead_s > settle + onset:
            raise InputError(f"{src}: [pretension] lead_s={pret.lead_s!r} fires before the settling phase starts "
                             f"(settle_s={settle!r}, onset {onset!r} s)")
    else:
        for key in ("pulse", "pretension"):
            if key in data:
                raise InputError(f"{src}: [{key}] does not apply to kind = 'elbow-jerk' (no vehicle motion)")
        jerk = _parse_elbow_jerk(src, data.get("elbow_jerk", {}))
        if jerk.jerk_time_s >= duration:
            raise InputError(f"{src}: [elbow_jerk] jerk_time_s={jerk.jerk_time_s!r} is after the record ends "
                             f"(duration_s={duration!r})")
    return Scenario(name=name, kind=kind, duration_s=duration, dt_s=dt, settle_s=settle, description=description,
                    pulse=pulse, pretension=pret or PretensionSpec(), elbow_jerk=jerk, source=src)


# --------------------------------------------------------------------------- pulses


def _pulse_values(spec: PulseSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ax = np.zeros_like(t)
    ay = np.zeros_like(t)
    if "ramp" in spec.kind:
        if spec.ramp_s > 0:
            frac = np.clip((t - spec.onset_s) / spec.ramp_s, 0.0, 1.0)
        else:
            frac = (t >= spec.onset_s).astype(float)
        ax += spec.ax_g * G * frac
        ay += spec.ay_g * G * frac
    if "sine" in spec.kind:
        tau = t - spec.sine_onset_s
        on = (tau >= 0) & (tau <= spec.cycles * spec.period_s)
        s = np.where(on, np.sin(2 * np.pi * tau / spec.period_s), 0.0)
        ax += spec.ax_amp_g * G * s
        ay += spec.ay_amp_g * G * s
    return ax, ay


def pulse_from_scenario(spec: Scenario, dt: float | None = None, duration: float | None = None, *,
                        t_start: float | None = None) -> Pulse:
    """Sample the scenario's pulse on t = t_start, t_start + dt, …, duration (defaults: −settle_s, dt_s,
    duration_s). The vehicle is at rest or at constant speed before the onset (zero acceleration); the
    elbow jerk test has no vehicle motion (all zeros)."""
    dt = spec.dt_s if dt is None else _number("dt", dt, positive=True)
    duration = spec.duration_s if duration is None else _number("duration", duration, positive=True)
    t0 = -spec.settle_s if t_start is None else _number("t_start", t_start)
    if t0 >= duration:
        raise InputError(f"t_start={t0!r} must be before duration={duration!r}")
    n = math.floor((duration - t0) / dt + 1e-9) + 1
    t = t0 + dt * np.arange(n)
    if t[-1] < duration - 1e-12 * max(1.0, abs(duration)):
        t = np.append(t, duration)
    if spec.pulse is not None:
        ax, ay = _pulse_values(spec.pulse, t)
    elif spec.samples is not None:  # a sampled pulse: linear interpolation, zero before its first sample
        ts, axs, ays = (np.asarray(x, float) for x in spec.samples[:3])
        ax = np.interp(t, ts, axs, left=0.0)
        ay = np.interp(t, ts, ays, left=0.0)
        if len(spec.samples) > 3:  # a yaw rate: zero before the first sample, like the accelerations
            yaw = np.interp(t, ts, np.asarray(spec.samples[3], float), left=0.0)
            return Pulse(jnp.asarray(t), jnp.asarray(ax), jnp.asarray(ay), jnp.asarray(yaw))
    else:
        ax = ay = np.zeros_like(t)
    return Pulse(jnp.asarray(t), jnp.asarray(ax), jnp.asarray(ay), None)


def read_pulse_csv(path: str | Path) -> Pulse:
    """Read a user pulse: columns ``time_s, ax_mps2, ay_mps2`` (+ optional ``yaw_rate_radps``), J211 frame, SI.

    Lines starting with ``#`` are comments. Errors name the file, the line and the value: missing
    columns, non-numeric or non-finite values, |a| ≥ 50 g, |yaw rate| ≥ 10 rad/s, time not strictly
    increasing, fewer than 2 rows. A yaw column of zeros is dropped (``yaw_rate_radps`` = None).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"pulse file not found: {path}")
    required = ("time_s", "ax_mps2", "ay_mps2")
    header, rows = read_csv_table(path, required, empty="empty (need a header time_s, ax_mps2, ay_mps2 and at least 2 rows)",
                                  hint="; need time_s, ax_mps2, ay_mps2 (+ optional yaw_rate_radps)")
    cols = list(required) + (["yaw_rate_radps"] if "yaw_rate_radps" in header else [])
    idx = {c: header.index(c) for c in cols}
    out: dict[str, list[float]] = {c: [] for c in cols}
    limit = MAX_ACCEL_G * G
    prev_t, prev_line = None, None
    for lineno, cells in rows:
        for c in cols:
            raw = cells[idx[c]].strip() if idx[c] < len(cells) else ""
            x = finite_number(f"{path}:{lineno}", c, raw)
            if c in ("ax_mps2", "ay_mps2") and abs(x) >= limit:
                raise InputError(f"{path}:{lineno}: {c}={raw!r} m/s^2 is out of range (|a| < {MAX_ACCEL_G:g} g "
                                 f"= {limit:g} m/s^2)")
            if c == "yaw_rate_radps" and abs(x) >= MAX_YAW_RATE:
                raise InputError(f"{path}:{lineno}: yaw_rate_radps={raw!r} is out of range (|r| < {MAX_YAW_RATE:g} "
                                 "rad/s)")
            out[c].append(x)
        t = out["time_s"][-1]
        if prev_t is not None and t <= prev_t:
            raise InputError(f"{path}:{lineno}: time_s={t!r} is not after {prev_t!r} (line {prev_line}); "
                             "time must be strictly increasing")
        prev_t, prev_line = t, lineno
    if len(out["time_s"]) < 2:
        raise InputError(f"{path}: {len(out['time_s'])} data row(s); a pulse needs at least 2")
    yaw = np.array(out["yaw_rate_radps"], dtype=float) if "yaw_rate_radps" in out else None
    if yaw is not None and not np.any(yaw != 0):
        yaw = None
    return Pulse(*(np.array(out[c], dtype=float) for c in required), yaw)  # float64 whatever JAX's default


def scenario_from_pulse(pulse: Pulse, *, name: str = "pulse", base: str = "braking", source: str = "<memory>") -> Scenario:
    """A vehicle scenario that runs a sampled pulse (``read_pulse_csv``): the record runs from t = 0 to
    the pulse's last sample; before its first sample the vehicle does not accelerate. Step, settling
    time and pre-tensioner settings come from the shipped scenario ``base`` (its pre-tensioner fires
    ``lead_s`` before the pulse's :attr:`Scenario.onset_s`)."""
    ref = load_scenario(base)
    t = np.asarray(pulse.time_s, float)
    duration = float(t[-1])
    if not duration > ref.dt_s:
        raise InputError(f"{source}: the pulse ends at time_s={duration!r} s; it must run past t = 0 "
                         f"(more than one step, {ref.dt_s} s)")
    yaw = None if pulse.yaw_rate_radps is None else np.asarray(pulse.yaw_rate_radps, float)
    moving = (np.asarray(pulse.ax_mps2) != 0) | (np.asarray(pulse.ay_mps2) != 0) | (False if yaw is None else yaw != 0)
    early = np.flatnonzero((t < 0) & moving)
    if early.size:
        raise InputError(f"{source}: acceleration or yaw at time_s={float(t[early[0]])!r} s, before t = 0 (the load's "
                         "onset, where the record starts after the settling phase); shift the pulse's time axis")
    if yaw is not None and yaw[0] != 0 and t[0] > -1e-12:
        raise InputError(f"{source}: yaw_rate_radps={float(yaw[0])!r} at the first sample (time_s={float(t[0])!r}); the vehicle "
                         "does not turn before its first sample, so a yaw rate must start from 0 (add a sample with 0 "
                         "yaw rate at or before that time)")
    cols = pulse[:3] if pulse.yaw_rate_radps is None else pulse[:4]
    samples = tuple(tuple(float(v) for v in np.asarray(x, float)) for x in cols)
    return Scenario(name=name, kind="vehicle", duration_s=duration, dt_s=ref.dt_s, settle_s=ref.settle_s,
                  description=f"vehicle pulse from {source}", pulse=None, pretension=ref.pretension,
                  samples=samples, source=source)


def j211_to_model(v):
    """A vector (..., 3) from the J211 vehicle frame (x fwd, y right, z down) to the model frame (x fwd,
    y left, z up): (x, y, z) → (x, −y, −z)."""
    v = jnp.asarray(v)
    return v * jnp.array([1.0, -1.0, -1.0], dtype=v.dtype)


def inertial_acceleration(pulse: Pulse, t):
    """The inertial field on the occupant, −a_vehicle(t), in the **model frame** (x fwd, y left, z up) [m/s²].

    Shape ``t.shape + (3,)``; linear interpolation of the sampled pulse (``jnp.interp``), held at the end
    values outside its time range. Jit-safe in ``t`` and in the pulse's arrays. Braking (ax < 0) gives
    +x (forward); a right turn (ay > 0) gives +y (to the left, outwards). The yaw rate's terms depend on
    each body's position and velocity: :func:`yaw_acceleration`.
    """
    t = jnp.asarray(t)
    ax = jnp.interp(t, pulse.time_s, pulse.ax_mps2)
    ay = jnp.interp(t, pulse.time_s, pulse.ay_mps2)
    f_j211 = jnp.stack([-ax, -ay, jnp.zeros_like(ax)], axis=-1)
    return j211_to_model(f_j211)


def yaw_rate(pulse: Pulse, t):
    """(ω_z, ω̇_z) of the vehicle frame in the **model frame** (z up) at ``t`` [rad/s, rad/s²]: the
    J211 yaw rate r interpolated linearly, ω_z = −r, ω̇_z the slope of the segment holding ``t`` (0
    outside the samples). (0, 0) for a pulse without yaw."""
    t = jnp.asarray(t)
    if pulse.yaw_rate_radps is None:
        z = jnp.zeros_like(t, dtype=jnp.result_type(t, float))
        return z, z
    ts, r = jnp.asarray(pulse.time_s), jnp.asarray(pulse.yaw_rate_radps)
    w = -jnp.interp(t, ts, r)
    slope = -jnp.diff(r) / jnp.diff(ts)
    k = jnp.clip(jnp.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2)
    inside = (t >= ts[0]) & (t < ts[-1])
    return w, jnp.where(inside, slope[k], 0.0)


def yaw_acceleration(pulse: Pulse, t, pos, vel):
    """The rotating vehicle frame's fictitious accelerations on points at ``pos`` moving with ``vel``
    (model frame, (..., 3) [m, m/s]): centrifugal −ω×(ω×p) = ω²(p_x, p_y, 0), Euler −ω̇×p =
    ω̇(p_y, −p_x, 0) and Coriolis −2ω×v = 2ω(v_y, −v_x, 0), with ω = (0, 0, ω_z) from :func:`yaw_rate`."""
    w, wd = yaw_rate(pulse, t)
    px, py = pos[..., 0], pos[..., 1]
    vx, vy = vel[..., 0], vel[..., 1]
    ax = w * w * px + wd * py + 2 * w * vy
    ay = w * w * py - wd * px - 2 * w * vx
    return jnp.stack([ax, ay, jnp.zeros_like(ax)], axis=-1)
