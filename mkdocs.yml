site_name: lylatherm_env
site_description: The LyLA-Therm adaptive controller, a Rust engine with Gymnasium environments.
repo_name: lylatherm_env
docs_dir: docs
exclude_docs: |
  griffe_rst_roles.py
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - The model: model.md
  - Using the package: usage.md
  - The command line: commands.md
  - Tasks:
      - tasks/index.md
      - LyLATherm-v0: tasks/LyLATherm-v0.md
      - LyLATherm-Noisy-v0: tasks/LyLATherm-Noisy-v0.md
      - LyLATherm-Disturbed-v0: tasks/LyLATherm-Disturbed-v0.md
      - LyLATherm-Disturbed-v1: tasks/LyLATherm-Disturbed-v1.md
      - LyLATherm-Disturbed-v2: tasks/LyLATherm-Disturbed-v2.md
      - LyLATherm-Changing-v0: tasks/LyLATherm-Changing-v0.md
      - LyLATherm-NoiseLevel-v0: tasks/LyLATherm-NoiseLevel-v0.md
      - LyLATherm-Lorenz-v0: tasks/LyLATherm-Lorenz-v0.md
      - LyLATherm-Ring-v0: tasks/LyLATherm-Ring-v0.md
  - Reproducing the paper: reproduce.md
  - RL results: results.md
  - Constrained RL: constrained.md
  - Examples: examples.md
  - Engine and speed: engine.md
  - Architecture: architecture.md
  - Your own plant: own_plant.md
  - The expression language: expressions.md
  - Reliability: reliability.md
  - Dependencies: dependencies.md
  - API reference: api.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  # The site works opened from files (file://...), search included: no server needed.
  - offline
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            extensions:
              - docs/griffe_rst_roles.py:RstRoles
