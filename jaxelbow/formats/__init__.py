"""File formats: the tidy test-data CSV and its corridors (:mod:`~jaxelbow.formats.dataset`),
WebPlotDigitizer exports (:mod:`~jaxelbow.formats.wpd`), ISO-MME folders (:mod:`~jaxelbow.formats.isomme`),
SAE J211 / ISO 6487 CFC filters (:mod:`~jaxelbow.formats.cfc`), LS-DYNA keyword files
(:mod:`~jaxelbow.formats.lsdyna`), and the one entry that re-reads a fit's data by its format
(:mod:`~jaxelbow.formats.readers`). The models' MJCF writers sit with their models
(``jaxelbow.models.*.export``). Nothing is imported here: import the submodules.
"""
