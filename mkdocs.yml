site_name: Kineverse
site_description: Articulation models as math
docs_dir: docs
site_dir: site
strict: true
nav:
  - Conventions: conventions.md
  - Design: design.md
  - Math: math.md
  - Serialization: serialization.md
  - Model: model.md
  - Kinematics: kinematics.md
  - Geometry: geometry.md
  - Motion: motion.md
  - Configuration tracker: tracker.md
  - Estimation: estimation.md
  - Network protocol: protocol.md
  - Simulator: sim.md
  - ROS 2: ros2.md
  - Viewer and recordings: viewer.md
  - Kitchen system: kitchen.md
  - API reference:
      - kineverse.math: api/math.md
      - kineverse.model: api/model.md
      - kineverse.kinematics: api/kinematics.md
      - kineverse.geometry: api/geometry.md
      - kineverse.motion: api/motion.md
      - kineverse.network: api/network.md
      - kineverse.estimation: api/estimation.md
      - kineverse.sim: api/sim.md
      - kineverse.apps: api/apps.md
      - kineverse.viewer: api/viewer.md
      - kineverse.interop: api/interop.md
      - kineverse.interop.ros2: api/ros2.md
      - kineverse.interop.mcap: api/mcap.md
      - kineverse.assets: api/assets.md
      - kineverse.errors: api/errors.md
plugins:
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false  # "a / b: ..." documents two parameters at once
              warn_missing_types: false  # the signature has the types
            show_source: false
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            force_inspection: true
