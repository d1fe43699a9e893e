site_name: rfnoc
site_description: Neighbouring optimal control of a differential-drive robot with range-limited RF sensing
repo_url: ""
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
  palette:
    primary: indigo
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - The model: model.md
  - Sweeps and reports: sweeps.md
  - Estimators: estimators.md
  - Sensing models and calibration: sensing.md
  - Designing a layout: layouts.md
  - Ablations: ablations.md
  - Scenario files: scenarios.md
  - rfnoc from Python: python.md
  - The log contract: log-contract.md
  - Reliability: reliability.md
  - Speed: speed.md
  - Development: development.md
  - API reference: reference.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
hooks:
  - mkdocs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            docstring_style: sphinx
            show_root_heading: true
            heading_level: 3
