# The docs site: mkdocs-material and mkdocstrings (pip install ".[docs]"; `mkdocs serve`).
# `.ci/run` builds it with --strict after the tests. Every Python block of these pages is run
# by tests/contracts/test_doc_examples.py (docs/extending.md, "Examples are checked").
site_name: armlaws
site_description: Design, simulate and compare control laws on articulated robot arms, built on Pinocchio
docs_dir: docs
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocs-jupyter:  # the notebook course (notebooks/, added as pages by mkdocs_hooks.py)
      include: ["*/notebooks/[0-9][0-9]_*.py"]
      execute: true  # the pages show the outputs: plots and the arm in 3D
      allow_errors: false  # a notebook that raises fails the build
      cache: false
      include_source: true  # a download button for the notebook's file
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            docstring_options:  # prose after a Parameters list reads as more parameters to griffe
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            members_order: source
hooks:
  - mkdocs_hooks.py  # the package's source laid out as installed, for mkdocstrings (package-dir)
validation:
  nav:
    omitted_files: info  # a page not in the nav yet is built, not an error
  links:
    not_found: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - The paper and its findings: guide/paper.md
      - The physical arm: guide/physical-arm.md
      - Results as tables and plots: guide/tables.md
      - Constraints and robustness: guide/constraints-robustness.md
      - Task space: guide/task-space.md
      - Any arm and sweeps: guide/any-arm-sweeps.md
      - Visualization: guide/visualization.md
      - Contact: guide/contact.md
      - Speed: guide/speed.md
      - The arm as its controller sees it: sensing.md
      - Running on an arm: hardware.md
      - The bridge firmware: firmware.md
      - Identification: identification.md
      - Limits, environment and exit statuses: limits.md
  - Learning:
      - Gymnasium environments: gym.md
      - The notebook course: course.md
      - 1. The arm and its model: notebooks/01_arm_and_model.py
      - 2. Feedback linearization: notebooks/02_feedback_linearization.py
      - 3. The incremental MPC: notebooks/03_mpc.py
      - 4. H-infinity, S and KS: notebooks/04_hinf.py
      - 5. The physical arm: notebooks/05_physical_arm.py
      - 6. On a device: notebooks/06_device.py
      - 7. Learning on the arm: notebooks/07_gym.py
  - Extending: extending.md
  - API reference: reference.md
  - Changelog: changelog.md
