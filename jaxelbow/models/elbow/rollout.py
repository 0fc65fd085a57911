"""The elbow's one entry point: ``simulate(params, subject, protocol, *, save=...)``.

Time stepping (docs/model.md §7): :func:`jaxelbow.integrate.heun_step` at the protocol's fixed
step inside ``jax.lax.scan``, on the :class:`~jaxelbow.models.elbow.dynamics.ElbowState` with the
right-hand side :func:`~jaxelbow.models.elbow.dynamics.rhs`. The delayed input (θ, ω)(t − δ) comes from
the shared delay line (:mod:`jaxelbow.control`): written every step, read at lag δ/Δt with linear
interpolation, so δ is continuous and differentiable, whole-step lags are exact, and δ = 0 is no
delay (the second Heun stage then reads the predictor: plain Heun). History before t = 0 is the
initial equilibrium (θ = ω = 0), so e_δ = 0 for t < δ. The load (the jerk mass from the cut on)
comes from the protocol's schedule, :meth:`Protocol.load_on`.

Why Heun at Δt = 1 ms: against Δt = 25 µs over 300 random parameter sets in ``BOUNDS``, the worst
hand-displacement error was 0.053 mm for the sets whose hand stays within 250 mm and 0.22 mm over
all of them (``python benchmarks/step_accuracy.py``; tests/test_simulate.py checks the 0.25 mm
bound and the second-order convergence by step halving).

Batching: every leaf of ``params`` and ``subject`` may carry leading batch axes (broadcast
together). The flat batch is laid out by :mod:`jaxelbow.execution` (latency-sorted balanced
chunks, threads over the CPU's cores for concrete calls, optional device sharding). The scan
carry is a named pytree of a few batch-shaped arrays; reverse-mode memory is bounded by
checkpointing blocks of output samples (about 2·sqrt(n_outputs) carries are kept).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ...control import DelayLine, delay_init, delay_lag, delay_push, delay_read
from ...errors import InputError
from ...execution import DEFAULT_EXECUTION, Execution, chunk_cap, is_concrete, map_chunks, sort_batch, spread_over_threads
from ...integrate import heun_step
from ...loop import SaveAt, run_loop
from .anthropometry import AVERAGE_SUBJECT, Subject, validate_subject
from .dynamics import ElbowState, activation_rate, build_plant, rhs
from .params import ElbowParams, validate_params
from .presets import preset
from .protocol import Protocol

__all__ = ["Trajectory", "Summary", "SAVE", "simulate", "summarize_trajectory", "output_times"]

#: What :func:`simulate` returns: ``"trajectory"`` (every output of :class:`Trajectory`), ``"hand"``
#: (only the hand displacement, what scoring and fitting need), ``"summary"`` (peak, its time and
#: the final value, reduced inside each chunk so memory stays flat for any batch).
SAVE = ("trajectory", "hand", "summary")


class Trajectory(NamedTuple):
    """A simulated response; every field but ``time`` has shape ``batch + (n_outputs,)`` (SI)."""

    time: jnp.ndarray  # [s], shape (n_outputs,)
    angle: jnp.ndarray  # θ [rad], flexion positive
    angular_velocity: jnp.ndarray  # ω [rad/s]
    hand_y: jnp.ndarray  # vertical hand displacement r_h sin θ [m], negative down
    active_torque: jnp.ndarray  # τ_a, actuator torque including the holding torque [N m]
    passive_torque: jnp.ndarray  # τ_p = −k θ − c(ω) ω [N m]


class Summary(NamedTuple):
    """Scalar features of the hand response, shape ``batch``."""

    peak_y: jnp.ndarray  # most negative hand displacement [m]
    peak_time: jnp.ndarray  # time of the peak [s]
    final_y: jnp.ndarray  # hand displacement at the end of the record [m]


class Carry(NamedTuple):
    """The scan carry: the integrated state and the delay line of (θ, ω)."""

    state: ElbowState
    delay: DelayLine


def output_times(protocol: Protocol, dtype=None) -> jnp.ndarray:
    return jnp.arange(protocol.n_outputs, dtype=dtype) * jnp.asarray(protocol.output_dt, dtype)


def _rollout(p: ElbowParams, subject: Subject, protocol: Protocol) -> dict:
    """One chunk: every leaf has shape (B,). Returns time-major (n_outputs, B) outputs."""
    plant = build_plant(subject, protocol)
    dtype = p.k.dtype
    dt, S = protocol.dt, protocol.substeps
    f = partial(rhs, plant, p, gravity=protocol.gravity, blend=protocol.damping_blend, activation=activation_rate(p))

    def stage(t, x, delayed):
        return f(x, delayed, protocol.load_on(t).astype(dtype))

    lag = delay_lag(p.latency, dt, protocol.buffer_length)  # a constant of the loop, not carried

    def substep(carry: Carry, n):
        x = carry.state
        line, taps = delay_push(carry.delay, lag, n, (x.angle, x.angular_velocity))
        x1, (tau_a, tau_p, hand_y) = heun_step(stage, n * dt, x, dt, delay_read(taps, lag, "now"),
                                               lambda xp: delay_read(taps, lag, "next", (xp.angle, xp.angular_velocity)))
        return Carry(x1, line), (x.angle, x.angular_velocity, hand_y, tau_a, tau_p)

    zeros = jnp.zeros(p.k.shape, dtype)
    state0 = ElbowState(zeros, zeros, zeros, zeros + plant.hold_torque)
    carry0 = Carry(state0, delay_init((zeros, zeros), protocol.buffer_length))
    # the Heun substeps written out; reverse mode stores one carry per block of about √n samples
    save = SaveAt(protocol.n_outputs, S, checkpoint="blocks", unroll=True)
    _, outs = run_loop(substep, carry0, save)
    names = ("angle", "angular_velocity", "hand_y", "active_torque", "passive_torque")
    return dict(zip(names, outs))  # (n_out, B) each


def _reduce(outs: dict, times, save: str) -> dict:
    """Time-major (n_outputs, B) outputs -> what ``save`` keeps, with the batch first."""
    if save == "trajectory":
        return {k: v.T for k, v in outs.items()}
    y = outs["hand_y"]
    if save == "hand":
        return {"hand_y": y.T}
    # min, argmin and last sample on the time-major layout: elementwise reductions across rows
    # (vectorised), where XLA's argmin along the minor axis of (B, n) took a third of the run at
    # 10 000 sets. The index is jnp.argmin's: the first minimum, or the first NaN if there is one.
    n = y.shape[0]
    peak = jnp.min(y, axis=0)
    hit = (y == peak) | jnp.isnan(y)
    k = jnp.min(jnp.where(hit, jnp.arange(n, dtype=jnp.int32)[:, None], n), axis=0)
    return {"peak_y": peak, "peak_time": times[k], "final_y": y[-1]}


def _bytes_per_set(protocol: Protocol, dtype) -> int:
    """What XLA:CPU's cost model charges one set for the per-step delay-line gather."""
    return (protocol.buffer_length + 4) * jnp.dtype(dtype).itemsize


@partial(jax.jit, static_argnames=("protocol", "save", "execution"))
def _run_flat(p: ElbowParams, s: Subject, protocol: Protocol, save: str, execution: Execution):
    times = output_times(protocol, p.k.dtype)

    def kernel(args):
        pc, sc = args
        return _reduce(_rollout(pc, sc, protocol), times, save)

    if p.k.shape[0] == 1:
        return kernel((p, s))
    args, unsort = sort_batch((p, s), p.latency)
    cap = chunk_cap(_bytes_per_set(protocol, p.k.dtype))
    return unsort(map_chunks(kernel, args, chunk_size=execution.chunk_size, cap=cap, devices=execution.devices))


def _prepare(params, subject, protocol, save, execution):
    if isinstance(params, str):
        params = preset(params)
    if not isinstance(params, ElbowParams):
        raise InputError(f"params must be an ElbowParams or a condition name, got {type(params).__name__}")
    if not isinstance(subject, Subject):
        raise InputError(f"subject must be a Subject, got {type(subject).__name__}")
    if not isinstance(protocol, Protocol):
        raise InputError(f"protocol must be a Protocol, got {type(protocol).__name__}")
    if save not in SAVE:
        raise InputError(f"save={save!r}; valid: {', '.join(SAVE)}")
    if not isinstance(execution, Execution):
        raise InputError(f"execution must be an Execution, got {type(execution).__name__}")
    if is_concrete((params, subject)):
        validate_params(params, max_latency=protocol.max_latency, dt=protocol.dt)
        validate_subject(subject)
    leaves = list(params) + list(subject)
    dtype = jnp.result_type(*leaves)
    if not jnp.issubdtype(dtype, jnp.floating):
        dtype = jnp.result_type(float)
    try:
        shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in leaves))
    except ValueError:
        raise InputError(
            "parameter and subject batch shapes do not broadcast: "
            + ", ".join(f"{n}{jnp.shape(x)}" for n, x in zip(ElbowParams._fields + Subject._fields, leaves))
        ) from None
    size = int(np.prod(shape)) if shape else 1
    flat = [jnp.broadcast_to(jnp.asarray(x, dtype), shape).reshape(size) for x in leaves]
    n = len(ElbowParams._fields)
    return ElbowParams(*flat[:n]), Subject(*flat[n:]), shape


def simulate(
    params: ElbowParams | str,
    subject: Subject = AVERAGE_SUBJECT,
    protocol: Protocol = Protocol(),
    *,
    save: str = "trajectory",
    execution: Execution = DEFAULT_EXECUTION,
):
    """Simulate the jerk-loading test for one parameter set or a batch of them.

    ``params``: an :class:`ElbowParams` (scalars, or arrays with leading batch axes) or a condition
    name for the paper's preset. ``subject`` may be batched too; shapes broadcast. ``save`` says
    what comes back (:data:`SAVE`): a :class:`Trajectory`, the hand displacement [m] of shape
    ``batch + (n_outputs,)``, or a :class:`Summary`. ``execution`` lays the batch out
    (:class:`jaxelbow.execution.Execution`; the default suits a CPU). jit-, vmap- and
    grad-compatible; concrete inputs are validated first (:class:`InputError` names the bad value).
    """
    p, s, shape = _prepare(params, subject, protocol, save, execution)
    workers = execution.n_workers() if is_concrete((p, s)) else 1
    run = partial(_run_flat, protocol=protocol, save=save, execution=execution)
    out = spread_over_threads(lambda a: run(*a), (p, s), workers) if workers > 1 else run(p, s)
    out = {k: v.reshape(shape + v.shape[1:]) for k, v in out.items()}
    if save == "hand":
        return out["hand_y"]
    if save == "summary":
        return Summary(**out)
    return Trajectory(time=output_times(protocol, p.k.dtype), **out)


def summarize_trajectory(traj: Trajectory) -> Summary:
    """The :class:`Summary` features of an existing trajectory."""
    y = traj.hand_y
    k = jnp.argmin(y, axis=-1)
    return Summary(peak_y=jnp.min(y, axis=-1), peak_time=traj.time[k], final_y=y[..., -1])
