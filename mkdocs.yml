# The documentation as a site: `pip install -e ".[docs]" && mkdocs build --strict`.
# The pages in docs/ are plain Markdown, read as they are on the forge too.
site_name: carsim
site_description: MuJoCo physics validation suite for trajectory tracking of a car-like robot
docs_dir: docs
exclude_docs: |
  *.py
theme:
  name: mkdocs
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - toc:
      permalink: false
  - tables
nav:
  - Home: index.md
  - Command line: cli.md
  - Python API: api.md
  - Scenarios: scenarios.md
  - The car: car.md
  - Plants: plants.md
  - Controllers: controllers.md
  - Results: results.md
  - Reports: reports.md
  - Refusals and exit statuses: refusals.md
  - Sweeps: sweeps.md
  - Performance: performance.md
  - Fast path: fast-path.md
  - Development: development.md
