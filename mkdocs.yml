site_name: glphong
site_description: Headless offscreen Phong/Gouraud rendering of triangle meshes with GLSL, checked against a NumPy oracle
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

hooks:
  - docs/hooks.py

exclude_docs: |
  hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Conventions: conventions.md
  - Scenes of objects: scenes.md
  - Outputs beyond colour: outputs.md
  - Datasets for training: datasets.md
  - Commands:
      - render: commands/render.md
      - info: commands/info.md
      - compare: commands/compare.md
      - demo: commands/demo.md
      - tweak: commands/tweak.md
      - watch: commands/watch.md
      - batch, turntable: commands/batch.md
  - Python API: api.md
  - Course API: course.md
  - Gallery: gallery.md
  - Performance: performance.md
  - Working on glphong: contributing.md
