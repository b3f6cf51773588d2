# The documentation site: `make docs` builds it into site/ in strict mode (every warning an
# error: a broken link or anchor, a page left out, a reference name that does not exist).
site_name: evade
site_description: Evasive navigation among intelligent pursuers with a Poisson potential field
docs_dir: docs
site_dir: site
strict: true
# the hook that writes the scenario-format and policies pages from the code
hooks:
  - docs/hooks/pages.py
exclude_docs: |
  hooks/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  # the model's $...$ mathematics, typeset by MathJax in the browser
  - pymdownx.arithmatex:
      generic: true
extra_javascript:
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - Using evade:
      - The scenario format: scenario-format.md
      - Policies: policies.md
      - Environments: environments.md
      - Worlds: worlds.md
      - Tournaments: tournaments.md
      - Bounds on the input: bounds.md
  - Results:
      - Overview: results.md
      - Performance (2-D): performance.md
      - Performance (3-D): performance3d.md
      - Tournaments and strength: tournament.md
      - Held-out option selection: heldout_selection.md
      - RL throughput: rl_performance.md
      - Learned baselines: learned.md
      - The learned-policy study: learned_study.md
  - Architecture: architecture.md
  - Contributing: contributing.md
  - API reference: api.md
