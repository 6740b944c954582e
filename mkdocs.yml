# The documentation site (make docs): the pages under docs/, the CLI reference generated from the
# command's own argparse definition, the figures from a run of `dqmr paper` and the tutorials'
# code run at build time (tools/docs_hooks.py), the Python API from the package's docstrings and type stubs
# (mkdocstrings), the Rust API from rustdoc (copied under rust/ by make docs). Strict: a warning,
# a broken internal link or anchor fails the build.
site_name: dqmr
site_description: Path following, maneuver regulation and time-optimal delay recovery for multirotors
docs_dir: docs
site_dir: target/site
strict: true
use_directory_urls: false
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - search.highlight
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            show_if_no_docstring: true
            docstring_style: sphinx
hooks:
  - tools/docs_hooks.py
validation:
  nav:
    omitted_files: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      check_paths: true
  - pymdownx.highlight
nav:
  - Getting started:
      - index.md
      - install.md
      - The paper in one command: paper.md
      - Commands at a glance: commands.md
      - Python at a glance: python.md
  - Tutorials:
      - Your own vehicle and path: tutorials/vehicle-and-path.md
      - Your own controller: tutorials/own-controller.md
      - A sweep and its figures: tutorials/sweep.md
      - A Gymnasium environment for a quadrotor: tutorials/gymnasium.md
      - Scoring a real flight: tutorials/real-flight.md
      - The controllers in C: tutorials/c-controller.md
  - How-to guides:
      - Write and check a scenario: scenarios.md
      - Run a sweep and read its figures: sweeps.md
      - Fly a controller of your own, or learn one: learning.md
      - Score a real flight's log: flight-logs.md
      - Run the controllers in C, from PX4 or ROS 2: embedded.md
      - Check a flight on MuJoCo: mujoco.md
      - Replay flights in Foxglove and PlotJuggler: viewers.md
  - Reference:
      - Command line: reference/cli.md
      - Scenario files: scenario-reference.md
      - Sweep files: sweep-reference.md
      - Metrics: metrics.md
      - Python API: reference/python.md
      - Rust API: reference/rust.md
  - Explanation:
      - The model: model.md
      - Vehicles and allocation: vehicles.md
      - Paths and the metrics λ, Δ: paths.md
      - Controllers: control.md
      - The TOPP bound: topp.md
      - Architecture: architecture.md
      - Implementation notes: implementation.md
  - Benchmarks:
      - Figures today: benchmarks.md
      - History: benchmarks-history.md
