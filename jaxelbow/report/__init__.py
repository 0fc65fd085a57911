"""Reporting: the elbow's figures (:mod:`~jaxelbow.report.figures`), the fit figure of any model
(:mod:`~jaxelbow.report.fit_figure`) and the self-contained HTML report of a fit
(:mod:`~jaxelbow.report.html`). Nothing is imported here: import the submodules.
"""
