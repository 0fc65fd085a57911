# Documentation site of jaxelbow: `python -m mkdocs build --strict` (tests/test_docs.py),
# `python -m mkdocs serve` to preview. Needs the `docs` extra (mkdocs, mkdocstrings[python]).
site_name: jaxelbow
site_description: >-
  A batched, differentiable JAX simulator of the active human elbow joint (Han & Choi 2016),
  scored with CORA and ISO/TS 18571.
docs_dir: docs
strict: true
exclude_docs: |
  hooks/

# Sphinx roles in the docstrings (:func:`x`) become optional cross-references.
hooks:
  - docs/hooks/sphinx_roles.py

theme:
  name: readthedocs   # built into MkDocs: no extra package, no web fonts
  navigation_depth: 3
  collapse_navigation: false

nav:
  - Home: index.md
  - The elbow model: model.md
  - The whole body: body.md
  - Models and layers: models.md
  - Scoring: scoring.md
  - Fitting and intervals: fitting.md
  - The muscle-driven generator: muscle.md
  - Channels: channels.md
  - File formats: formats.md
  - Command line: cli.md
  - API reference:
      - Overview: api/index.md
      - jaxelbow: api/jaxelbow.md
      - jaxelbow.control: api/control.md
      - jaxelbow.integrate, loop, sampling: api/integrate.md
      - jaxelbow.execution: api/execution.md
      - jaxelbow.model: api/model.md
      - jaxelbow.reference: api/reference.md
      - jaxelbow.resources: api/resources.md
      - jaxelbow.models.elbow: api/elbow.md
      - jaxelbow.models.body: api/body.md
      - jaxelbow.metrics: api/metrics.md
      - jaxelbow.formats (test data): api/dataset.md
      - jaxelbow.fit: api/fit.md
      - jaxelbow.sweep: api/sweep.md
      - jaxelbow.synth: api/synth.md
      - jaxelbow.report: api/figures.md
      - Interoperability (ISO-MME, CFC, report, ARCGen, LS-DYNA): api/interop.md

# Broken links, links to pages outside the nav and unknown anchors are warnings, so --strict
# turns them into errors.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - def_list
  - footnotes

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # The docstrings are plain prose (no Google/NumPy/Sphinx sections): render them as
            # Markdown without parsing sections, so the style parsers raise no spurious warnings.
            # Missing modules, unresolved cross-references and broken links still fail the build.
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: false
            show_if_no_docstring: true
            merge_init_into_class: true
