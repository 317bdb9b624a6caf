# The manual: `pip install -e ".[docs]"`, then `mkdocs build --strict` (links and anchors checked;
# .ci/run builds it) or `mkdocs serve`. The tables between `<!-- generated: NAME -->` markers come
# from the code: `python -m hubev_gym.tools.docs_tables --write` (tests/test_docs_generated.py).
site_name: HubEV-Gym
site_description: Gymnasium environment and benchmark for torque allocation in four-wheel hub-motor electric vehicles
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
nav:
  - Overview: index.md
  - Environments: environments.md
  - Physics: physics.md
  - Policies: policies.md
  - Training: training.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Reliability: reliability.md
  - Design: design.md
  - Changelog: changelog.md
hooks:
  - hubev_gym/tools/docs_tables.py
markdown_extensions:
  - toc:
      permalink: false
  - tables
  - fenced_code
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
