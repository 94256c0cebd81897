# The documentation site: `make docs` builds it into site/ with --strict (CI builds it too, in
# tests/integration/test_docs.py). Pages are docs/*.md; the home page, the scenario reference and
# the CLI reference are generated at build time by scripts/docs_hooks.py.
site_name: riskmpc
site_description: Data-driven distributionally robust CVaR MPC for safe multi-robot navigation
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
hooks:
  - scripts/docs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
      # GitHub's anchors (unicode kept, as in "#what-α-means-in-practice"), so links work in both.
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
validation:
  nav:
    omitted_files: info
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: info
exclude_docs: |
  data/**/*.md
nav:
  - Home: index.md
  - Getting started: usage.md
  - Concepts and method: method.md
  - Results: results.md
  - Performance: performance.md
  - Runtime and ROS: runtime.md
  - Physics: physics.md
  - Reference:
      - Scenario files: reference/scenario.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
  - Development: development.md
