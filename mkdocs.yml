site_name: hrclab
site_description: Human-robot collaboration decision-making, from the papers' studies to your own.
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
hooks:
  - docs/hooks/doctest_fence.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Getting started: index.md
  - Tutorials:
      - Your own decision problem: tutorials/decision-problem.md
      - Running a study: tutorials/study.md
      - Training an agent on Camelot-v0: tutorials/camelot-agent.md
      - A room grid on Dask: tutorials/room-dask.md
  - Guides:
      - Design: design.md
      - The Camelot Jr. study: camelot.md
      - The leader-follower room: room.md
      - The room's findings: room-findings.md
      - Studies with people: study.md
      - The room in real time: study-room.md
      - Human models: humans.md
      - Environments: envs.md
      - ROS 2: ros.md
      - Adding a scenario: adding-a-scenario.md
  - API reference:
      - hrclab: api/hrclab.md
      - Decision methods: api/methods.md
      - Planning, beliefs, humans: api/planning.md
      - Scenarios: api/scenarios.md
      - Environments and learning: api/envs.md
      - Experiments and data: api/experiments.md
