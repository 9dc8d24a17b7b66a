site_name: potnav
site_description: >-
  A potential-field and gradient-descent navigation sandbox: polygon worlds, JAX potentials,
  descent planners that label their failures, trajectory timing, a Pymunk robot and a
  Gymnasium environment.
docs_dir: docs
site_dir: site
# docs/figures is a link to figures/ (the gallery that `make demo` renders) and
# docs/tutorial.ipynb to examples/tutorial.ipynb: only the pictures are published.
exclude_docs: |
  figures/**/*.csv
  figures/**/*.json
  figures/**/*.npz

# Strict-friendly: every link, anchor and page is checked, and `mkdocs build --strict`
# turns any of these warnings into a failure.
strict: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.tabs
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - navigation.footer
    - toc.follow
    - search.suggest
    - search.highlight
    - content.code.copy

nav:
  - Home:
      - index.md
      - Tutorial: tutorial.ipynb
      - Gallery: gallery.md
  - Manual:
      - Worlds: worlds.md
      - Fields: fields.md
      - Planning: planning.md
      - Trajectories: timing.md
      - Arms: arms.md
      - Physics and agents: envs.md
      - The command line: cli.md
      - Explorer: explore.md
      - Layout: layout.md
  - API reference:
      - Worlds: api/worlds.md
      - Fields: api/fields.md
      - Navigation: api/navigation.md
      - Arms: api/arms.md
      - Envs: api/envs.md
      - Pipeline: api/pipeline.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.superfences

plugins:
  - search
  # The tutorial notebook as a page, with the outputs it was saved with (the suite runs it:
  # tests/test_tutorial.py).
  - mkdocs-jupyter:
      execute: false
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            # The layers' folders install under potnav (setuptools' package-dir), which
            # Griffe cannot follow on its own; the extension attaches them (see its docstring).
            extensions:
              - tools/griffe_potnav.py:PotnavLayers
            docstring_style: google
            docstring_options:
              # Most arguments carry no annotation, and several docstrings describe two
              # arguments on one line ("v_max, a_max: ..."), which Google style reads as
              # one unknown name: both are shown as written, without a warning.
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            members_order: source
            heading_level: 3
            show_root_heading: true
            show_root_full_path: true
            filters:
              - "!^_"            # private names (and dunders) hidden
