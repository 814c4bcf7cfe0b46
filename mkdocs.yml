# Documentation site: `make docs` builds it into site/ (mkdocs build --strict); `make test` checks it builds.
site_name: boundtrack
site_description: Trajectory tracking for wheeled mobile robots with hard velocity limits (Serrano et al., Robotica).
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy

nav:
  - Home: index.md
  - Using boundtrack:
      - User guide: guide.md
      - Command line: cli.md
      - Scenario files: scenarios.md
      - The run specification: spec.md
      - Output files: outputs.md
      - Paths and robot limits: paths.md
      - Acceleration and wheel-speed limits: limits.md
  - How it works:
      - Design and conventions: design.md
      - The exact solver: solver.md
      - Speed laws and driving direction: speed-laws.md
      - Corners, the corner preview: corners.md
      - Floor planning: plan.md
      - Robot limits in the NLP: robot-limits-nlp.md
      - The batched engine: batched.md
      - Optimal bounded tracking: optimal.md
  - Experiments:
      - Paper claims: claims.md
      - Comparison with other controllers: compare.md
      - "The limit in the comparison: IAE / optimum": comparison.md
      - "Case study: reaching a person": casestudy.md
      - Sweeps, campaigns and clusters: sweeps.md
      - Measured results: results.md
  - Ecosystem:
      - ROS 2 node and bags: ros2.md
      - Browser report and ir-sim: report-and-irsim.md
  - API reference:
      - Public API: api/index.md
      - boundtrack.core: api/core.md
      - boundtrack.solvers: api/solvers.md
      - boundtrack.control: api/control.md
      - boundtrack.sim: api/sim.md
      - boundtrack.spec: api/spec.md
      - boundtrack.baselines: api/baselines.md
      - boundtrack.casestudy: api/casestudy.md
      - boundtrack.io: api/io.md
      - boundtrack.plot: api/plot.md
      - boundtrack.experiments: api/experiments.md
  - Changelog: changelog.md

# Broken links and anchors are warnings, and strict turns warnings into errors.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

hooks:
  - tools/mkdocs_hooks.py

watch:
  - src
  - tools
  - CHANGELOG.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # boundtrack's one-line parameter descriptions and Sphinx roles, read as numpy style.
            extensions:
              - tools/griffe_docstrings.py
            docstring_style: numpy
            inherited_members: true
            filters: public
            members_order: source
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            heading_level: 2
