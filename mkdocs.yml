site_name: attjax
site_description: Batched, differentiable spacecraft attitude propagation in JAX
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks.py
  doctest_blocks.py
  benchmark_tables.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false
      include_source: true
      allow_errors: false
      cache_dir: build/mkdocs-jupyter
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 2
            filters: public
            extensions:
              - docs/doctest_blocks.py:DoctestBlocks
nav:
  - Getting started: index.md
  - Conventions: conventions.md
  - Capabilities:
      - Representations and checks: representations.md
      - Closed forms and the exact solution: exact.md
      - Torques, tensors and gyrostats: torques.md
      - The environment: environment.md
      - Long horizons: splitting.md
      - Identification: identification.md
      - Sweeps: sweeps.md
  - Extending attjax: extending.md
  - Design notes: design.md
  - First call and compile time: first_call.md
  - Benchmarks: benchmarks.md
  - Notebooks:
      - The seed's figures: notebooks/01_paper.ipynb
      - Three representations: notebooks/02_representations.ipynb
      - Identification: notebooks/03_identification.ipynb
      - Monte Carlo: notebooks/04_monte_carlo.ipynb
      - Torques: notebooks/05_torques.ipynb
      - Long horizons: notebooks/06_long_horizons.ipynb
      - Telemetry: notebooks/07_telemetry.ipynb
      - The geomagnetic field: notebooks/08_magnetic.ipynb
  - API reference: api.md
