site_name: TendonWalker
site_description: >-
  A MuJoCo tendon-driven biped, the paper's nominal controller, a residual PPO policy and the
  generalised energy recovery ratio, after "Dynamics and energy recovery of a walking mechanism".
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

# The run directories under docs/ are data (the trained runs the pages cite), and the hook is
# build code: neither is a page.  The figure tables (docs/figures/*.md) are built as pages
# outside the nav, so the pages can link them.
exclude_docs: |
  runs/
  hooks/

hooks:
  - docs/hooks/env_page.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences

validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - The environment: environment.md
  - The walker and its controller: controller.md
  - The analytic walker: analytic.md
  - Training: training.md
  - Evaluation, Fig. 5 and Fig. 4: evaluation.md
  - Export and the hardware runtime: export.md
  - Sweeps on Ray Tune: sweeps.md
  - Command-line tools: cli.md
  - Extending: extending.md
  - Performance: performance.md
  - Tests: testing.md
  - Results: results.md
  - API reference:
      - tendon_walker_env: api/package.md
      - analysis: api/analysis.md
      - config: api/config.md
      - sim: api/sim.md
      - tasks: api/tasks.md
      - envs: api/envs.md
      - runs: api/runs.md
      - evaluation: api/evaluation.md
      - training: api/training.md
      - export: api/export.md
      - cli: api/cli.md
  - Changelog: changelog.md
