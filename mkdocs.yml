site_name: capture4d
site_description: In-the-wild 4D human-scene capture on a CPU, as a Snakemake workflow (after EmbodMocap)
docs_dir: docs
site_dir: site
exclude_docs: |
  /hooks/
hooks:
  - docs/hooks/reference.py   # writes config.md (from the schema) and rules.md (from rules/*.smk) at build time
theme:
  name: material
  font: false                 # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Use it:
      - Inputs: inputs.md
      - Rules: rules.md
      - Configuration reference: config.md
      - Re-runs: reruns.md
      - Cluster and environments: cluster.md
  - Branches:
      - Monocular baseline: monocular.md
      - Simulator and policy: simulator.md
      - Dataset and report: dataset.md
  - Project:
      - Development: development.md
      - Decisions: decisions.md
