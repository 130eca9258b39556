# The documentation site: `mkdocs build --strict` (CI, `.ci/run`) or `mkdocs serve`.
# Install with `pip install -e '.[docs]'`.
site_name: pacs
site_description: Parallel scheduling of planning and action of a mobile robot (Miura & Shirai)
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

watch:
  - README.md
  - src
  - scripts

hooks:
  - scripts/docs_hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  # Lists as GitHub renders them: nested items and continued paragraphs indented by 2.
  - mdx_truly_sane_lists:
      nested_indent: 2
      truly_sane: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - scripts/griffe_roles.py
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            show_if_no_docstring: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - Command line: cli.md
  - Experiments at scale: experiments.md
  - Live robots: robots.md
  - Recording runs for Foxglove: recording.md
  - Writing a domain: writing-a-domain.md
  - The doors world: domains/doors.md
  - Results: results.md
  - Architecture: architecture.md
  - Testing: testing.md
  - API reference:
      - Overview: api/index.md
      - Core: api/core.md
      - Gate world: api/gate.md
      - Doors world: api/doors.md
      - Experiments: api/experiments.md
      - Simulated robots: api/robots.md
      - Figures, animations and recordings: api/presentation.md
