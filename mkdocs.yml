site_name: ParachuteGlide
site_description: >-
  The 5-DOF gliding-parachute model of de Matteis and de Socio: fast batch integration, the paper's
  stochastic analysis, and a Gymnasium control benchmark with steering agents.
repo_name: parachute-glide
docs_dir: docs
strict: true
exclude_docs: |
  hooks.py
  griffe_numpy_ends.py
  data/*.json

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo

hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_numpy_ends.py:NumpySectionEnds
            docstring_style: numpy
            docstring_options:
              ignore_init_summary: true
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_signature_annotations: false
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            inherited_members: false
            show_submodules: false
            heading_level: 2
            merge_init_into_class: true

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

nav:
  - Home: index.md
  - Installation: installation.md
  - Quickstart: quickstart.md
  - The model: model.md
  - Turbulence: turbulence.md
  - The uncertain world: uncertain.md
  - The paper's results: paper.md
  - Environments: envs/index.md
  - Steering: steering.md
  - Integrations: integrations.md
  - Footprints at scale: footprints.md
  - Performance: performance.md
  - Guarantees: guarantees.md
  - Research log: research-log.md
  - Changelog: changelog.md
  - API reference: api/index.md
