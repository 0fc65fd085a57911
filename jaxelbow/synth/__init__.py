"""Synthetic test data, labelled SYNTHETIC wherever they are written: the muscle-driven elbow
generator (:mod:`~jaxelbow.synth.muscle`, the default of ``jaxelbow synth``), the PID-model
generator (:mod:`~jaxelbow.synth.pid`) and the whole body's demonstration (:mod:`~jaxelbow.synth.body`).
Nothing is imported here: import the submodules.
"""
