site_name: eeso
site_description: EESO/ESO trajectory tracking of wheeled mobile robots - simulation, analysis, reproduction of the paper
docs_dir: docs
strict: true
exclude_docs: |
  gen/
  metrics.json

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: teal

hooks:
  - docs/gen/hooks.py

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocs-jupyter:
      execute: true
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Reproduce the paper: tutorials/paper.md
      - Your own robot and trajectory: tutorials/own-robot.md
      - Robustness study with a sweep: tutorials/robustness.md
      - Embedding the controller: tutorials/embedding.md
      - "Notebook: EESO against ESO": notebooks/headline.ipynb
  - User guide:
      - Package map: guide/package.md
      - Scenario files: guide/scenarios.md
      - Metrics: guide/metrics.md
      - Real-world effects: guide/effects.md
      - Sweeps and Monte Carlo: guide/sweeps.md
      - Analysis, tuning and maps: guide/analysis.md
      - Engines and performance: guide/engines.md
      - Extending eeso: guide/extending.md
      - Development: guide/development.md
  - Methods:
      - The nine compared: methods/index.md
      - "nleso: nonlinear (fal) ESO": methods/nleso.md
      - "fteso: finite-time ESO": methods/fteso.md
      - "smc: sliding mode on the EESO": methods/smc.md
      - "pid: PID with feed-forward": methods/pid.md
      - "kinematic: kinematic law, wheel loops": methods/kinematic.md
  - Results:
      - Claims and their conditions: claims.md
      - Paper reproduction: reproduction.md
      - MuJoCo plant: mujoco.md
      - Benchmarks: benchmarks.md
      - "Benchmark suite: leaderboard": bench.md
      - Bounds: bounds.md
      - Certificate and margins: certificate.md
      - Reliability: reliability.md
  - Tools:
      - C export: c_export.md
      - Explorer: explorer.md
      - Gymnasium environment: gym.md
      - "ROS 2 nodes": ros.md
  - Reference:
      - Contracts: reference/contracts.md
      - Scenario keys: reference/scenario.md
      - CLI: reference/cli.md
      - Python API: reference/api.md
