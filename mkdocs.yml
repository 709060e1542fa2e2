# The documentation site: `pip install -r docs/requirements.txt && mkdocs build --strict` (site/),
# `mkdocs serve` while editing. mkdocs-material for the pages, mkdocstrings (python handler,
# numpy docstrings) for the API reference read from python/, mkdocs-gallery for examples/,
# whose scripts run at every build (a failing example fails the build).
site_name: roadgraph
site_description: Road layout masks, probability maps and georeferenced maps into road graphs
repo_name: roadgraph
docs_dir: docs
site_dir: site
exclude_docs: |
  requirements.txt
  griffe_sphinx_roles.py
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: blue grey

nav:
  - Guide: index.md
  - Examples: generated/gallery
  - API reference:
      - The parser pipeline: api/pipeline.md
      - Parsing: api/parsing.md
      - Graphs and graph files: api/graph.md
      - Large and georeferenced maps: api/maps.md
      - Synthetic layouts, noise and OSM data: api/data.md
      - Metrics: api/metrics.md
      - Models: api/models.md
      - Training and experiments: api/training.md
      - Drive-through mapping: api/drive.md
  - Benchmarks: benchmarks.md
  - Experiments: experiments.md
  - Map metrics: map-metrics.md
  - Conventions: conventions.md
  - Training at scale: training-at-scale.md
  - Development: development.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - gallery:
      examples_dirs: examples
      gallery_dirs: docs/generated/gallery
      filename_pattern: "/plot_"
      ignore_pattern: "_paths\\.py"
      within_subsection_order: FileNameSortKey
      download_all_examples: false
      image_scrapers: [matplotlib]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            # the docstrings' Sphinx roles (:func:`x`) shown as inline code
            extensions:
              - docs/griffe_sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            # keyword arguments documented by name (``**params``) and types given in the signature
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2
