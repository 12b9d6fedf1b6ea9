# The documentation site (`make docs`: mkdocs build --strict into build/site/).
# MkDocs + Material + mkdocstrings rather than Sphinx: the pages are Markdown like the README they
# came from (moved nearly verbatim, one source of truth), and the API reference is read from the
# Google-style docstrings already in the code (docs/developer.md says more).
site_name: regdyn
site_description: Closed-form regressor dynamics -> verified C and Python code for adaptive control
docs_dir: docs
site_dir: build/site
strict: true
exclude_docs: |
  hooks.py
  docgen/
  tutorials/*.py
  __pycache__/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.suggest

hooks:
  - docs/hooks.py  # CLI page from the argparse parser, Performance from bench/*.json, figures/

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      # tutorials show the tested scripts themselves; a missing file fails the build
      base_path: [".", "docs"]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [build/api-src]  # written by docs/hooks.py: the installed layout
          options:
            docstring_style: google
            docstring_options:
              # the code documents related arguments together ("q0, qd0: initial state") and
              # takes types from the annotations, which griffe's Google parser would flag
              warn_unknown_params: false
              warn_missing_types: false
              warnings: false
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - tutorials/index.md
      - A DH robot from scratch: tutorials/dh-robot.md
      - A vendor URDF arm: tutorials/urdf-arm.md
      - Calling the generated code from Python and C: tutorials/calling-code.md
      - Adaptive position control: tutorials/adaptive-control.md
      - Identifying an arm from a log: tutorials/identify.md
      - Impedance control against a wall: tutorials/impedance.md
      - Two arms sharing a load: tutorials/two-arms.md
  - How-to guides:
      - Troubleshooting: howto/troubleshooting.md
      - Regenerate after a spec change: howto/regenerate.md
      - Choose gains: howto/gains.md
      - Run sweeps on a cluster: howto/sweeps.md
      - Controllers in C/C++ (fused steps): howto/fused-steps.md
      - Robots from a URDF: howto/urdf.md
      - Force control and cooperating arms: howto/force-control.md
  - Reference:
      - Robot spec format: reference/spec.md
      - Generated folder: reference/generated-folder.md
      - Generated C API: reference/c-api.md
      - Command line: reference/cli.md
      - Python API:
          - regdyn: reference/api/regdyn.md
          - regdyn.generated: reference/api/generated.md
          - regdyn.identify: reference/api/identify.md
          - regdyn.runtime: reference/api/runtime.md
          - regdyn.runtime.control: reference/api/control.md
          - regdyn.runtime.sim: reference/api/sim.md
  - Explanation:
      - How the regressor is derived: explanation/derivation.md
      - Parameter vectors: explanation/parameters.md
      - Thesis map: explanation/thesis-map.md
      - "Chapter 4: sensitivity and the PR2": explanation/chapter4-fidelity.md
      - Identification in detail: explanation/identification.md
      - Physically consistent adaptation: explanation/natural-adaptation.md
      - Composite adaptation: explanation/composite-adaptation.md
      - Glossary: explanation/glossary.md
  - Reproduced experiments: experiments.md
  - Performance:
      - performance.md
      - Measurement log: performance-log.md
  - Developer guide: developer.md
