# The documentation site: `pip install ".[docs]"`, then `mkdocs build --strict` (tests/python/test_docs.py runs it).
site_name: quadpath
site_description: Energy-aware path following for multirotors (Gandolfo et al., IEEE TCST 2017)
docs_dir: docs
site_dir: site
strict: true
# the hook is a script beside the pages, not a page
exclude_docs: |
  gen_cpp_reference.py
  griffe_quadpath.py
  __pycache__/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    scheme: default

markdown_extensions:
  - tables
  - mdx_truly_sane_lists:       # nested lists indented by 2 spaces, as the pages (and GitHub) write them
      nested_indent: 2
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

hooks:
  - docs/gen_cpp_reference.py   # the C++ reference, one page per header, from their /// comments

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            extensions:
              - docs/griffe_quadpath.py:QuadpathDocs   # re-exports are the API; brackets in docstrings are text
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: true
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started:
      - Install: install.md
      - The two commands: commands.md
      - Architecture: architecture.md
  - Guide:
      - Python: python.md
      - Paths: paths.md
      - "Onboard: quadpath-node": onboard.md
      - "Fly a vehicle: quadpath-mavlink": mavlink.md
      - "Analysis: quadpath-analyze": analysis.md
      - Beyond the paper: energy.md
      - Many flights, many logs: batch.md
      - The battery model (Crazyflie 2.0): battery.md
      - C++: cpp.md
      - Examples: examples.md
  - About the implementation:
      - Choices where the paper is silent: choices.md
      - Benchmarks: benchmarks.md
      - Sources: sources.md
  - Python API:
      - Overview: reference/python/index.md
      - quadpath: reference/python/quadpath.md
      - quadpath.paths: reference/python/paths.md
      - quadpath.sim: reference/python/sim.md
      - quadpath.energy: reference/python/energy.md
      - quadpath.io: reference/python/io.md
      - quadpath.analysis: reference/python/analysis.md
      - quadpath.onboard: reference/python/onboard.md
      - quadpath.parallel: reference/python/parallel.md
      - quadpath.report: reference/python/report.md
      - quadpath.plotting: reference/python/plotting.md
      - quadpath.errors: reference/python/errors.md
  - C++ reference: reference/cpp/index.md
