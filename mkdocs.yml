# The manual as a site: `make docs` builds it in strict mode into site/ (a broken link, a missing
# page, a missing table or an API object that does not resolve fails the build; tests/test_docs.py).
site_name: GL lighting testbench
site_description: OpenGL fixed-function lighting against Mitsuba 3 path-traced light, term by term
docs_dir: docs
site_dir: site
use_directory_urls: false  # the built pages open from the file system too
strict: true
exclude_docs: |
  tables/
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
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    scheme: default
    primary: blue grey

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: [docs/tables]
      check_paths: true  # a table the pages include but tools/docs-tables.py has not written fails the build

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null  # the docstrings are prose, with GL names and units
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2

nav:
  - Home: index.md
  - Getting started:
      - Set-up: setup.md
      - run-bench and its outputs: run-bench.md
      - "From Python: a notebook": notebook.md
      - Scene files: scenes.md
  - What it measures:
      - The comparison: comparison.md
      - The physical mapping and the ladder: mapping.md
  - Subcommands:
      - shader: shader.md
      - shader --program: programs.md
      - compare-image: compare-image.md
      - fit: fit.md
      - sweep: sweep.md
      - import: import.md
      - "glTF: import, export, the port": gltf.md
      - export: export.md
      - lab: lab.md
      - laws: laws.md
      - perf: perf.md
  - Testing:
      - The pytest plugins: plugin.md
      - References and the test suite: references.md
  - Reference:
      - results.json: results.md
      - The code's layout: layout.md
      - API:
          - bench.run: api/run.md
          - bench.scene: api/scene.md
          - bench.gl: api/gl.md
          - bench.physical: api/physical.md
          - bench.compare: api/compare.md
          - bench.base.terms: api/terms.md
          - bench.pytest_plugin: api/pytest-plugin.md
          - bench.tools.shader.grading: api/grading.md
