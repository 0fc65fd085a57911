"""Synthetic test data, labelled SYNTHETIC wherever they are written: the muscle-driven elbow
generator (:mod:`~jaxelbow.synth.muscle`, the default of ``jaxelbow synth``) and the PID-model
generator (:mod:`~jaxelbow.synth.pid`). The whole body's synthetic demonstration is made by its model
(:mod:`jaxelbow.models.body.data`: ``synthetic_body_traces``, ``synthetic_body_tests``). Nothing is imported here: import the submodules.
"""
