"""The whole-body active occupant: 15 rigid segments, 14 joints (30 joint DOF + the pelvis's free joint).

First layer: :mod:`jaxelbow.models.body.anthropometry` (segment masses, lengths, centres of mass and inertia
from stature, body mass and sex, de Leva 1996) and :mod:`jaxelbow.models.body.builder` (the MuJoCo model,
built with ``mujoco.MjSpec``, its seated initial postures, and the subject-dependent fields that let a
batch of subjects share one compiled program: they are arguments, not constants). The passive joint elements, the active
(PID + latency) torques and the seat, belt and floor penalties are computed in JAX on top of it.
Nothing heavy is imported here: import the submodules.
"""
