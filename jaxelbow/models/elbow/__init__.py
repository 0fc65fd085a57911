"""The 1-DOF active elbow of Han & Choi (2016): the model's own stages.

anthropometry (segments from stature and mass) → params / presets (the paper's Table 3 and its unit
reading) → protocol (loads, timing, the load schedule) → dynamics (the equation of motion, ``rhs``)
→ rollout (time stepping and the one entry point ``simulate``); ``model`` adapts it to the
interface that fit, sweep and population use (:mod:`jaxelbow.model`). The control law, the delay
line, the integrator and the execution policy are shared with the other models and live at the
package's top level.
"""
