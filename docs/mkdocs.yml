# The krasovskii documentation: `bash docs/build.sh` (strict, offline, about half a minute).
site_name: krasovskii
site_description: Linear time-delay systems with distributed delays, checked verdicts
docs_dir: pages
site_dir: _site
strict: true
use_directory_urls: false

theme:
  name: material
  font: false            # no web fonts: the site is self-contained
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo

hooks:
  - hooks.py

plugins:
  - search
  - offline
  - markdown-exec
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [../src]
          options:
            extensions:
              - griffe_rst_roles.py:RstRoles
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true
            show_if_no_docstring: false

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.tabbed:
      alternate_style: true
  - pymdownx.snippets:
      base_path: [docs/pages, src/krasovskii/examples]
      check_paths: true

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - "Tutorial: an oscillator with fading memory": tutorial.md
  - The paper's examples:
      - "Example 4.1: stability windows": examples/example-4-1.md
      - "Example 4.2.1: L2 synthesis": examples/example-4-2-1.md
      - "Example 4.2.2: robust synthesis": examples/example-4-2-2.md
  - python-control: python-control.md
  - "Proofs: ball arithmetic": proofs.md
  - "Several delays: a functional per segment": several-delays.md
  - "Several delays: the shipped examples": examples/several-delays-examples.md
  - "H2 norms and H2 design": h2.md
  - "Estimators and output feedback": estimators.md
  - "Speed and size": performance.md
  - Reference:
      - System files: system-files.md
      - Command line: cli.md
      - "Results and their status": results.md
      - "API: model": api/model.md
      - "API: tasks": api/tasks.md
      - "API: judges": api/judges.md
      - "API: LMIs": api/lmi.md
      - "API: proofs": api/proofs.md
      - "API: interface": api/interface.md
      - "API: errors and limits": api/errors.md
  - How the paper is read: paper.md
