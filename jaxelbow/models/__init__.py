"""The models, side by side: :mod:`jaxelbow.models.elbow` (the 1-DOF active elbow of Han & Choi 2016)
and :mod:`jaxelbow.models.body` (the whole-body active occupant on MuJoCo). Each implements the
typed interface of :mod:`jaxelbow.model`; a third model is a third folder here (docs/models.md).
Nothing is imported here: import the submodules.
"""
