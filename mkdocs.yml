site_name: hiac_design
site_description: Design and verification of hybrid impedance and admittance control (HIAC)
docs_dir: docs
theme:
  name: mkdocs
  highlightjs: false   # the theme would load it from a CDN: the site must work offline
strict: true
nav:
  - Home: index.md
  - User guide: user-guide.md
  - Theory: theory.md
  - Findings about the paper: findings.md
  - Duty-cycle map: duty-map.md
  - Tuning: tuning.md
  - Design: design.md
  - ADP: adp.md
  - Benchmarks: benchmarks.md
  - Models: models.md
  - Your controller: controllers.md
  - Robot logs and trust: logs.md
  - Passivity: passivity.md
  - Contact and MuJoCo: contact.md
  - Running on a cluster: cluster.md
  - Code organisation: architecture.md
  - What the tests compare: testing.md
  - Reference:
      - Configuration: reference/configuration.md
      - Command line: reference/cli.md
      - API: reference/api.md
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.arithmatex:
      generic: true
hooks:
  - docs/hooks/mathml.py   # LaTeX to MathML at build time: the maths renders offline
  - docs/hooks/registries.py   # the engines', exports' and checks' tables from the code
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
exclude_docs: |
  figures/*.py
  hooks/*.py
