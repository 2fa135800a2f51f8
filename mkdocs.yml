site_name: suspension-preview
site_description: Delay-aware stochastic optimal preview LQG for an active quarter car, with FMI 2.0 co-simulation FMUs
docs_dir: docs
strict: true
exclude_docs: |
  hooks.py
hooks:
  - docs/hooks.py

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
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Using it:
      - Command line: cli.md
      - File formats: formats.md
      - Sweeps: sweeps.md
      - Inputs and limits: limits.md
  - FMUs and tools:
      - The FMU contract: fmu_contract.md
      - The two FMU families: fmus.md
      - Toolchains: toolchains.md
      - The loop as one system: system.md
      - SSP: ssp.md
      - Real-time runs on a bench: hil.md
  - Method and study:
      - The method: method.md
      - The structured design: design.md
      - Random streams: random_streams.md
      - The paper study: study.md
      - The reproduction's report: study/report.md
  - Developing:
      - Architecture: architecture.md
      - Tests, benchmarks, parameters: developing.md
      - Changelog: changelog.md
  - API:
      - Library: api/index.md
      - common.errors: api/common.errors.md
      - core.scenario: api/core.scenario.md
      - core.road: api/core.road.md
      - core.road_profile: api/core.road_profile.md
      - core.noise: api/core.noise.md
      - core.discretize: api/core.discretize.md
      - core.augment: api/core.augment.md
      - core.structured_design: api/core.structured_design.md
      - core.lqg: api/core.lqg.md
      - simulation.analysis: api/simulation.analysis.md
      - simulation.simulate: api/simulation.simulate.md
      - simulation.margin: api/simulation.margin.md
      - reports.metrics: api/reports.metrics.md
      - reports.comfort: api/reports.comfort.md
      - reports.result_set: api/reports.result_set.md
      - fmi.instance: api/fmi.instance.md
      - fmi.plan: api/fmi.plan.md
      - fmi.master: api/fmi.master.md
      - fmi.pacing: api/fmi.pacing.md
      - fmi.system: api/fmi.system.md
      - fmi.ssp: api/fmi.ssp.md
      - fmi.build: api/fmi.build.md
      - fmi.native: api/fmi.native.md
      - sweeps.sweep_file: api/sweeps.sweep_file.md
      - sweeps.sweep: api/sweeps.sweep.md
      - commands.run: api/commands.run.md
      - commands.system_run: api/commands.system_run.md
      - commands.reproduce: api/commands.reproduce.md
