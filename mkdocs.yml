# The documentation site: `make docs` (mkdocs build --strict) writes it into site/.
# Nothing is fetched at build time; the browser loads MathJax from a CDN only on a page that
# has math (docs/javascripts/mathjax.js). docs/dependencies.md says why each package is there.
site_name: coop-pin
site_description: Decentralized output-feedback adaptive control of cooperative robots, on Pinocchio
docs_dir: docs
site_dir: site
strict: true

# docs/ also holds what builds the pages, and the snippets pages include
exclude_docs: |
  hooks.py
  __pycache__/
  benchmarks/latest.md

hooks:
  - docs/hooks.py

theme:
  name: material
  font: false            # no web fonts from a CDN: the system's
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

extra_javascript:
  - javascripts/mathjax.js

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Your own robot: own-robot.md
  - Library and protocols: library.md
  - Driving real robots: hardware.md
  - Reference:
      - Scene files: scene.md
      - Command line: cli.md
      - Run folders: run-folder.md
      - Errors: errors.md
  - Sweeps: sweeps.md
  - Theory: theory.md
  - Benchmarks: benchmarks.md
  - Tests: tests.md
  - Dependencies: dependencies.md
  - Changelog: changelog.md
  - API:
      - "import coop_pin": api/index.md
      - coop_pin.scene: api/scene.md
      - coop_pin.control: api/control.md
      - coop_pin.plant: api/plant.md
      - coop_pin.desired: api/desired.md
      - coop_pin.simulate, compiled_loop: api/simulate.md
      - coop_pin.metrics: api/metrics.md
      - coop_pin.margin: api/margin.md
      - coop_pin.experiments: api/experiments.md
      - coop_pin.app.run: api/app-run.md
      - coop_pin.interfaces: api/interfaces.md
      - coop_pin.errors: api/errors.md

# links between pages, and their anchors, are checked (a warning fails the strict build)
validation:
  links:
    anchors: warn
