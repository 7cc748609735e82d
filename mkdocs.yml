# The docs site: `mkdocs build --strict` (make test runs it) or `mkdocs serve` to read it locally.
site_name: swarm_clean
site_description: A MuJoCo testbed in which swarms of e-puck robots learn to clean tiled floors
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  _hooks/
hooks:
  - docs/_hooks/repository.py  # the repository's other files beside the docs, so links into them are checked

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:  # --8<-- "path" includes a repository file (docs/policy_example.py) as it is
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            # The package's docstrings name grouped or untyped parameters ("per_metre, per_radian, ...",
            # **make_env_kwargs) in their Args: sections; griffe would warn on each, failing --strict.
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - Simulation and sensors: simulation.md
      - The tile backend: tile-backend.md
      - Features: features.md
      - Controllers and videos: controllers.md
      - Learners: learners.md
      - Other libraries: interfaces.md
      - Command line: cli.md
      - Architecture: architecture.md
      - Performance: performance.md
      - Limitations: limitations.md
  - Experiments:
      - Index: experiments/README.md
      - Reference suite: experiments/reports/reference_suite.md
      - "Runs 5 and 8: until clean": experiments/reports/runs5_8_until_clean.md
      - Communication (planners): experiments/reports/communication.md
      - Radio versus marks: experiments/reports/radio_vs_marks.md
      - Learners with radio and marks: experiments/reports/comm_learners.md
      - "Radio and marks: 2 to 10 robots on tiles": experiments/reports/comm_tiles.md
      - Robot vacuum: experiments/reports/vacuum.md
      - Relational learners: experiments/reports/relational.md
      - Throughput: experiments/reports/throughput.md
      - The suite on tiles: experiments/reports/tile_suite.md
      - The suite where its curves flatten: experiments/reports/converged.md
      - Learners that aim at the planners: experiments/reports/learners.md
      - "Runs 5 and 8: a working learner": experiments/reports/runs5_8_working_learner.md
      - Continuous control: experiments/reports/continuous_control.md
      - "A recurrent actor (LSTM)": experiments/reports/recurrent.md
  - API:
      - Overview: api/index.md
      - core and maps: api/maps.md
      - sim: api/sim.md
      - task: api/task.md
      - task.features: api/features.md
      - policies: api/policies.md
      - runs: api/runs.md
      - learn: api/learn.md
      - analysis: api/analysis.md
      - interfaces: api/interfaces.md
