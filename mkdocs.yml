site_name: spacepeg
site_description: Compliant peg-in-hole assembly with space manipulators, on Pinocchio.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # the docstrings document related arguments together ("q, v: ... [rad, rad/s]")
            # and carry their types in the signatures
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]
nav:
  - Home: index.md
  - Guide:
      - Your own arm: own-arm.md
      - "The claims on the Panda": own-arm-study/own-arm-study.md
      - "The claims on xarm7 (30 seeds)": own-arm-study-xarm7/own-arm-study.md
  - Theory:
      - How the paper's gaps were filled: paper-deviations.md
      - Stiffness (Section 2.2): stiffness.md
      - Optimisation (Section 3.2): optimization.md
      - Environment and contact: environment.md
      - Controllers (Section 4): controllers.md
      - The closed loop in parts: loop.md
      - Free-floating base: floating.md
      - Results: results.md
      - "The paper's claims, settled": study/claims.md
      - Campaigns on dask: campaigns.md
      - A Gymnasium environment: gym.md
      - Performance: performance.md
  - Reference:
      - spacepeg.paper: reference/paper.md
      - spacepeg.dh: reference/dh.md
      - spacepeg.model: reference/model.md
      - spacepeg.arms: reference/arms.md
      - spacepeg.stiffness: reference/stiffness.md
      - spacepeg.optimize: reference/optimize.md
      - spacepeg.trajectory: reference/trajectory.md
      - spacepeg.contact: reference/contact.md
      - spacepeg.servo: reference/servo.md
      - spacepeg.control: reference/control.md
      - spacepeg.critic: reference/critic.md
      - spacepeg.task: reference/task.md
      - spacepeg.sensor: reference/sensor.md
      - spacepeg.plant: reference/plant.md
      - spacepeg.simulate: reference/simulate.md
      - spacepeg.scenarios: reference/scenarios.md
      - spacepeg.experiments: reference/experiments.md
      - spacepeg.experiment_setup: reference/experiment_setup.md
      - spacepeg.campaign: reference/campaign.md
      - spacepeg.critic_fits: reference/critic_fits.md
      - spacepeg.campaign_plots: reference/campaign_plots.md
      - spacepeg.study: reference/study.md
      - spacepeg.gym: reference/gym.md
      - spacepeg.floating: reference/floating.md
      - spacepeg.impact: reference/impact.md
      - spacepeg.predictors: reference/predictors.md
      - spacepeg.free_flight: reference/free_flight.md
      - spacepeg.viz: reference/viz.md
      - spacepeg.meshcat_server: reference/meshcat_server.md
      - spacepeg.errors: reference/errors.md
