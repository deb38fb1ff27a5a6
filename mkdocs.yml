site_name: flexsat
site_description: Differentiable simulator of gravity-gradient satellites with flexible booms (Kharitonova 1966), in JAX
repo_name: flexsat
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest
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

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  # $...$ and $$...$$: rendered as MathML at build time by tools/docs_hooks.py (offline)
  - pymdownx.arithmatex:
      generic: true

extra_css:
  - stylesheets/equations.css

# Built at build time by the hooks: reference/configuration.md, reference/cli.md, api/*.md (from
# the code), and the notebooks of notebooks/ (rendered with their stored outputs).
hooks:
  - tools/docs_hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false
      include_source: true
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true  # flexsat.simulate: the public path of each name
            filters: ["!^_"]  # no private names
            line_length: 80  # signatures wrapped by ruff (the docs extra)
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            show_bases: false
            merge_init_into_class: true
            heading_level: 2

exclude_docs: |
  figures/*.py

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - Studies:
      - Identification (fit): studies/fit.md
      - Design: studies/design.md
      - Sensitivities: studies/sensitivity.md
      - Monte Carlo: studies/montecarlo.md
      - Stability maps: studies/stability.md
      - Linear models (linearize): linearize.md
  - Beyond the paper:
      - Overview: beyond/overview.md
      - Root springs and dashpots: beyond/root_springs.md
      - Solar thermal bending: beyond/thermal.md
      - Aerodynamic torque: beyond/aero.md
      - Active damping and guidance: beyond/control.md
      - Stability maps: beyond/stability.md
  - Notebooks:
      - "1. Getting started": notebooks/01_getting_started.ipynb
      - "2. Fit and design": notebooks/02_fit_and_design.ipynb
      - "3. Monte Carlo": notebooks/03_monte_carlo.ipynb
      - "4. Beyond the paper": notebooks/04_beyond_the_paper.ipynb
  - Reference:
      - Configuration: reference/configuration.md
      - Command line: reference/cli.md
      - "API: physics": api/physics.md
      - "API: simulation": api/numerics.md
      - "API: studies": api/studies.md
      - "API: interface": api/interface.md
      - Output files: outputs.md
  - Verification:
      - Verification: verification.md
      - Closed forms: verification_closed_forms.md
      - Cross-check with the seed: seed_crosscheck.md
  - Benchmarks:
      - Benchmarks: benchmarks.md
      - "Performance: fast start and progress": performance.md
  - Design notes:
      - Architecture: architecture.md
      - Integrators: integrators.md
      - Reliability: reliability.md
