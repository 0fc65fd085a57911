"""The equation of motion of the forearm on the elbow (docs/model.md §4): ``rhs`` and its torques.

    I(t) θ'' = τ_g + τ_p + τ_a

with θ the forearm elevation from the initial horizontal posture (θ < 0: hand down, extension).
The :class:`Plant` is built once from a subject and a protocol; :func:`rhs` is the right-hand side
of the state equation, ``rhs(plant, params, state, delayed, load)``; the torque functions are pure,
elementwise, and work on scalars or batch arrays alike. The active torque is the shared control
law (:func:`jaxelbow.control.controller`: PID, activation dynamics, saturation) on the delayed angle error.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..._fastmath import sincos
from ...control import activation_rate as _filter_rate
from ...control import controller
from .anthropometry import Subject, arm_segments
from .params import ElbowParams
from .protocol import Protocol

__all__ = ["Plant", "ElbowState", "build_plant", "rhs", "activation_rate", "passive_torque", "damping"]


class Plant(NamedTuple):
    """Inertial and gravitational constants of forearm + hand + loads (SI)."""

    inertia: jnp.ndarray  # I_arm: forearm, hand and static load about the elbow [kg m^2]
    jerk_inertia: jnp.ndarray  # added once the jerk mass is attached: m_j L_f^2 (0 in force-step mode)
    gravity_moment: jnp.ndarray  # m_f r_f + m_h r_h + m_s r_h [kg m]
    jerk_moment: jnp.ndarray  # m_j L_f [kg m]
    hold_torque: jnp.ndarray  # τ_0 = g (m_f r_f + m_h r_h + m_s r_h) [N m]
    grip: jnp.ndarray  # r_h [m]: the hand marker radius, y = r_h sin θ


class ElbowState(NamedTuple):
    """The integrated state; each field has the batch shape."""

    angle: jnp.ndarray  # θ [rad], flexion positive
    angular_velocity: jnp.ndarray  # ω [rad/s]
    error_integral: jnp.ndarray  # ∫₀ᵗ e_δ ds [rad s]
    activation: jnp.ndarray  # a: the active torque after first-order activation dynamics [N m] (unused when activation_tau = 0)


def build_plant(subject: Subject, protocol: Protocol) -> Plant:
    """docs/model.md §3: the subject's segments plus the static load at the grip and the jerk load at the wrist."""
    seg = arm_segments(subject)
    m_s, m_j = protocol.static_mass, protocol.jerk_mass
    inertia = seg.inertia + m_s * seg.grip**2
    jerk_inertia = m_j * seg.forearm_length**2 if protocol.jerk_mode == "attached" else 0.0 * seg.forearm_length
    moment = seg.gravity_moment + m_s * seg.grip
    return Plant(
        inertia=inertia,
        jerk_inertia=jerk_inertia,
        gravity_moment=moment,
        jerk_moment=m_j * seg.forearm_length,
        hold_torque=protocol.gravity * moment,
        grip=seg.grip,
    )


def damping(omega, c_ext, c_flex, blend):
    """Direction-dependent damping: c_ext for ω < 0 (extension), c_flex for ω > 0 (flexion).

    With ``blend`` = ω_s > 0 the switch is the logistic c_ext + (c_flex − c_ext) σ(ω/ω_s), which is
    differentiable and within (c_flex − c_ext)·|ω| σ(−|ω|/ω_s) N·m of the hard switch.
    """
    if blend == 0:
        return jnp.where(omega < 0, c_ext, c_flex)
    return c_ext + (c_flex - c_ext) * jax.nn.sigmoid(omega / blend)


def passive_torque(theta, omega, p: ElbowParams, blend):
    """K-joint: τ_p = −k θ − c(ω) ω."""
    return -p.k * theta - damping(omega, p.c_ext, p.c_flex, blend) * omega


def activation_rate(params: ElbowParams):
    """(on, 1/T) of the activation dynamics of ``params.activation_tau`` (:func:`jaxelbow.control.activation_rate`)."""
    return _filter_rate(params.activation_tau)


def rhs(plant: Plant, params: ElbowParams, state: ElbowState, delayed, load, *, gravity: float, blend: float,
        activation=None):
    """The state's time derivative and the outputs (τ_a, τ_p, hand y = r_h sin θ) at one point.

    ``delayed`` = (θ, ω)(t − δ) from the delay line; ``load`` = 1 once the jerk mass acts, else 0
    (the protocol's schedule). The error is e = θ_ref − θ with θ_ref = 0. With activation dynamics
    (``activation_tau`` > 0) the PID command drives a' = (u − a)/T and a is the torque; otherwise
    the command acts directly (``activation``: :func:`activation_rate`, if already computed). The
    torque is saturated at ``tau_max`` (inf: off).
    """
    p = params
    tau_a, d_integral, d_activation = controller(
        -delayed[0], -delayed[1], state.error_integral, p.kp, p.ki, p.kd, plant.hold_torque,
        activation=state.activation, filter_rate=activation_rate(p) if activation is None else activation,
        tau_max=p.tau_max)
    tau_p = passive_torque(state.angle, state.angular_velocity, p, blend)
    inertia = plant.inertia + load * plant.jerk_inertia
    moment = plant.gravity_moment + load * plant.jerk_moment
    sin, cos = sincos(state.angle)  # one evaluation serves gravity and the output
    tau_g = -gravity * cos * moment  # τ_g = −g cos θ · Σ m r (the jerk mass included once it acts)
    alpha = (tau_g + tau_p + tau_a) / inertia
    rate = ElbowState(state.angular_velocity, alpha, d_integral, d_activation)
    return rate, (tau_a, tau_p, plant.grip * sin)
