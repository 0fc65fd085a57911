"""The active-joint control law shared by every model: a PID torque on a delayed error, activation
dynamics and saturation, and the delay line that holds the error's history (docs/model.md §4, §7).

    u(t)   = τ_0 + K_p e_δ(t) + K_i ∫₀ᵗ e_δ(s) ds + K_d ė_δ(t),   e_δ(t) = e(t − δ),  e_δ = e_hist for t < δ
    a'(t)  = (u − a) / T          (activation dynamics, where T > 0; a is then the torque)
    τ_a(t) = clip(a or u, −τ_max, τ_max)

All pieces are pure functions over arrays: the elbow calls them with one entry per parameter set
(shape ``(B,)``), the whole body with one entry per joint degree of freedom. Nothing here knows
which model it serves, nor how it integrates: :func:`controller` returns the torque and the time
derivatives of the controller's states (∫e and a), and each plant's integrator integrates them
with its own state (Heun for the elbow, MuJoCo's semi-implicit Euler for the body).

The delay line is a small pytree with ``delay_init`` / ``delay_push`` / ``delay_read``, the way an
optax transformation pairs ``init`` / ``update``: state in, state out, no hidden mutation. The
per-channel lag (:class:`Lag`, from :func:`delay_lag`) is a constant of the run, computed before
the loop and not carried (docs/model.md §7). Every channel (array entry) has its own latency, read
with linear interpolation
between the two neighbouring samples, so the output is differentiable in δ; whole-step lags are
exact and δ = 0 is no delay at all (not one step). It serves one-stage integrators (read at
``"now"``: t_n − δ) and two-stage ones such as Heun's method (``"next"``: t_{n+1} − δ, where a lag
below one step interpolates towards the stage's predictor, which is not in the buffer yet).

No JAX library ships a differentiable delay line: a ring buffer with fractional reads is the
standard construction. The buffer is a flat ``(length × channels,)`` array per signal component,
written with one ``dynamic_update_slice`` and read with one gather per step: at step n the reads
need samples n−i0+1, n−i0 and n−i0−1 (i0 = whole steps of lag); the last two were fetched in the
two steps before and ride along in the state, so each push gathers only sample n−i0+1. Typical
step::

    lag = delay_lag(latency, dt, length)            # once, outside the loop
    line = delay_init(history, length)              # in the carry
    line, taps = delay_push(line, lag, n, sample)   # every step
    delayed = delay_read(taps, lag, "now")
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

import jax
import jax.numpy as jnp

__all__ = ["pid_torque", "controller", "activation_rate", "Lag", "DelayLine", "Taps", "delay_lag", "delay_init", "delay_push", "delay_read", "delay_length"]


def pid_torque(error, error_integral, error_rate, kp, ki, kd, bias=0.0):
    """τ = bias + K_p e + K_i ∫e + K_d ė, elementwise (the caller passes the delayed error).

    ``bias`` is the feed-forward holding torque τ_0 that keeps the posture before the load.
    """
    return bias + kp * error + ki * error_integral + kd * error_rate


def activation_rate(time_constant):
    """(on, 1/T) of the activation dynamics: on where the time constant T > 0, 1/T there and 0 elsewhere.

    A constant of the run: compute it once, before the loop (docs/model.md §7).
    """
    on = time_constant > 0
    return on, jnp.where(on, 1.0 / jnp.where(on, time_constant, 1.0), 0.0)


def controller(error, error_rate, error_integral, kp, ki, kd, bias=0.0, *, activation=None, filter_rate=None,
               tau_max=None):
    """The active torque and the controller states' derivatives at one point (module docstring).

    ``error``, ``error_rate``: the delayed error e_δ and its rate; ``error_integral``: ∫e_δ (a state).
    With ``filter_rate`` = :func:`activation_rate` (T) and ``activation`` = a (a state) the command
    u drives a' = (u − a)/T and a is the torque where T > 0; without them u acts directly.
    ``tau_max``: saturation (None: none). Returns ``(torque, d_integral, d_activation)``:
    d_integral = e_δ; d_activation is None without activation dynamics.
    """
    command = pid_torque(error, error_integral, error_rate, kp, ki, kd, bias)
    if filter_rate is None:
        tau, d_activation = command, None
    else:
        on, inv_tau = filter_rate
        tau, d_activation = jnp.where(on, activation, command), (command - activation) * inv_tau
    if tau_max is not None:
        tau = jnp.clip(tau, -tau_max, tau_max)
    return tau, error, d_activation


def delay_length(max_latency: float, dt: float) -> int:
    """Rows of a delay line holding lags up to ``max_latency``: 0 … ceil(max_latency/dt), plus
    the next row for the interpolation."""

    return int(math.ceil(max_latency / dt - 1e-9)) + 2


class Lag(NamedTuple):
    """The constant part of a delay line: per channel, δ/Δt = whole + frac, and all that follows
    from it; computed once, before the loop (docs/model.md §7)."""

    whole: Any  # (C,) int32: i0 = floor(δ/Δt), clipped to the buffer
    frac: Any  # (C,): δ/Δt − i0, in [0, 1]
    shift: Any  # (C,) int32: (length + 1 − i0) mod length, the row offset of sample n−i0+1
    zero: Any  # (C,) bool: i0 == 0 (δ < Δt)
    columns: Any  # (C,) int32: 0 … C−1


class DelayLine(NamedTuple):
    """The history of a signal (a tuple of components, each of shape ``(C,)``): the state carried
    from step to step. Before the push of step n, ``ahead`` holds sample n−i0 (fetched at step
    n−1) and ``behind`` sample n−i0−1."""

    buffers: tuple  # per component: flat (length * C,) ring buffer, row r = sample at step ≡ r (mod length)
    ahead: tuple
    behind: tuple


class Taps(NamedTuple):
    """What :func:`delay_read` needs at step n: samples n−i0+1 (``newer``; stale when i0 = 0), n−i0
    (``now``) and n−i0−1 (``older``). Not carried: two of them are the next step's line."""

    newer: tuple
    now: tuple
    older: tuple


def delay_lag(latency, dt: float, length: int, channels: int | None = None) -> Lag:
    """The :class:`Lag` of ``latency`` [s] (shape ``(C,)``, or broadcast to ``channels``) at step ``dt``.

    Lags beyond the buffer (only reachable under jit, where values are not checked) are held at its
    end rather than extrapolated.
    """
    latency = jnp.asarray(latency)
    lag = (latency if channels is None else jnp.broadcast_to(latency, (channels,))) / dt
    i0 = jnp.clip(jnp.floor(lag), 0, length - 2)
    # jnp.where, not clip: clip's gradient is halved where frac sits exactly on a bound
    frac = lag - i0
    frac = jnp.where(frac > 1.0, 1.0, jnp.where(frac < 0.0, 0.0, frac))
    i0 = i0.astype(jnp.int32)
    return Lag(i0, frac, (length + 1 - i0) % length, i0 == 0, jnp.arange(i0.shape[0], dtype=jnp.int32))


def delay_init(history: Sequence, length: int) -> DelayLine:
    """A delay line of ``length`` rows whose past (t < 0) is the constant ``history`` (a tuple of
    ``(C,)`` arrays)."""
    history = tuple(jnp.asarray(h) for h in history)
    buffers = tuple(jnp.tile(h, length) for h in history)
    return DelayLine(buffers, history, history)


def delay_push(line: DelayLine, lag: Lag, n, sample: Sequence) -> tuple[DelayLine, Taps]:
    """Write the samples of step ``n`` (a tuple like ``history``): the advanced line, and the taps
    that :func:`delay_read` reads at this step."""
    C = lag.whole.shape[0]
    length = line.buffers[0].shape[0] // C
    pos = n % length
    now = tuple(jnp.where(lag.zero, s, h) for s, h in zip(sample, line.ahead))  # lag 0: the sample itself
    q = pos + lag.shift
    # the wrap is one compare and select, not an integer division per element
    idx = jnp.where(q >= length, q - length, q) * C + lag.columns
    buffers, newer = [], []
    for b, s in zip(line.buffers, sample):
        b = jax.lax.dynamic_update_slice(b, s, (pos * C,))
        buffers.append(b)
        newer.append(b.at[idx].get(mode="promise_in_bounds"))
    newer = tuple(newer)
    return DelayLine(tuple(buffers), newer, now), Taps(newer, now, line.behind)


def delay_read(taps: Taps, lag: Lag, at: str = "now", predictor: Sequence | None = None) -> tuple:
    """The delayed signal at step n from the push's ``taps``, by linear interpolation.

    ``at="now"``: the value at t_n − δ. ``at="next"``: at t_{n+1} − δ; where δ < Δt that lies
    between sample n and the stage's ``predictor`` of sample n+1, which must then be given (without
    it, such channels read a stale buffer row). At step 0 a lag below one step interpolates between
    the history and sample 0, which equals the history when the run starts at rest (both models).
    """
    f = lag.frac
    if at == "now":
        a, b = taps.now, taps.older
    elif at == "next":
        if predictor is None:
            a = taps.newer
        else:
            a = tuple(jnp.where(lag.zero, p, x) for p, x in zip(predictor, taps.newer))
        b = taps.now
    else:
        raise ValueError(f"delay_read at={at!r}; valid: now, next")
    return tuple((1 - f) * x + f * y for x, y in zip(a, b))
