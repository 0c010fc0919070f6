site_name: jaxnav
site_description: Differentiable nonlinear Kalman filtering and RTK/MIMU integrated navigation in JAX
docs_dir: docs
site_dir: site
strict: true
validation:
  links:
    anchors: warn   # a link to a missing heading fails the strict build
    unrecognized_links: warn
# No site_url: the site is built and served locally (mkdocs serve, or mkdocs build and any static
# server); material's search and navigation work without it.

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - search.highlight
    - search.suggest
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/brightness-7
        name: dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/brightness-4
        name: light mode

hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      execute: false          # the notebooks are rendered with their committed outputs
      include: ["notebooks/*.ipynb"]
      include_source: true
      ignore_h1_titles: true  # the nav's short titles, not the notebooks' first headings
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # Arguments are described in prose with their shapes and units, not types
              # (the signatures carry jaxtyping annotations).
              warn_missing_types: false
              # Several arguments share one entry ("model, m0, P0: ..."), and equinox modules
              # document their fields under the class's Args.
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: false
            separate_signature: true
            line_length: 100
            members_order: source
            show_if_no_docstring: true
            heading_level: 2
            filters: ["!^_"]
            extensions:
              - docs/griffe_roles.py

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

exclude_docs: |
  *.py
  /screenshots/

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - The generic layer: guide/generic.md
      - Square-root filters: guide/square-root.md
      - Iterated filters and smoothers: guide/iterated.md
      - Navigation from a config: guide/navigation.md
      - "Real data: the recipe": guide/real-data.md
      - Monte Carlo and sweeps: guide/monte-carlo.md
      - Studies you design: guide/studies.md
      - Motion files (gnss-ins-sim): guide/motion-files.md
      - Noise learning: guide/noise-learning.md
      - Faults and exit statuses: guide/faults.md
      - Outputs that survive interruption: guide/faults-outputs.md
      - "Real data: the handheld walk": guide/walk.md
      - Alignment, time offset and tuning: guide/walk-tuning.md
      - Sensor-fault and input checks: guide/faults-checks.md
      - "The publisher's EKF as a baseline": guide/publisher-baseline.md
  - Results:
      - Paper reproductions: results/reproductions.md
      - When does the augmented filter pay?: results/augmented.md
      - jaxnav against its peers: results/peers.md
      - Gradients: results/gradients.md
  - Notebooks:
      - Cubature moments: notebooks/01_cubature_moments.ipynb
      - Paper reproduction: notebooks/02_paper_reproduction.ipynb
      - Monte Carlo: notebooks/03_monte_carlo.ipynb
      - Noise learning: notebooks/04_noise_learning.ipynb
      - Real data: notebooks/05_real_data.ipynb
      - When the augmented filter pays: notebooks/06_when_augmented_pays.ipynb
  - Reference:
      - reference/index.md
      - jaxnav: reference/jaxnav.md
      - jaxnav.nav: reference/nav.md
      - jaxnav.ins: reference/ins.md
      - jaxnav.learn: reference/learn.md
      - jaxnav.io: reference/io.md
      - jaxnav.pipeline: reference/pipeline.md
      - Configuration: config.md
      - Command line: reference/cli.md
  - Design: design.md
  - Benchmarks:
      - benchmarks.md
      - Benchmark scripts: benchmark-scripts.md
  - Development: development.md
  - Changelog: changelog.md
