# IGV node (`igv ros run --config examples/ros/igv_node.yaml`) against the simulator bridge
# (`igv ros sim-bridge`, see igv_sim.launch): the bundled demo episode, find a Book in procthor-dev-41.
# Every key is optional except what the backends need; unknown keys are errors. Full list: docs/robot.md.
# Relative paths resolve against this file's folder.

# The target comes from /igv/target (the bridge publishes it, latched); set it here to fix it instead.
target: null
# Scene graph of time T. With a sim: block the node builds it there on first use (~15 s) and reuses it.
prior: ../../outputs/ros/prior_procthor-dev-41_seed0.json
# The robot knows the house's extent from its earlier visit; these are the bundled house's bounds, so the
# node's map grid is exactly the one `igv search` uses (null: the scene graph's extent plus a margin).
map_bounds: [0.0, 0.0, 12.427, 8.284]

# The control contract with the bridge: one agent action = one Twist held for control_period_s.
output: twist                  # or subgoal: geometry_msgs/PoseStamped on topics.subgoal for a nav stack
control_period_s: 0.5          # the bridge's --control-period must be the same
max_linear: 0.5                # m/s: 0.25 m per step
max_angular: 1.0471975511965976  # rad/s: 30 degrees per step
camera_timeout_s: 30.0         # lock-step: no frame arrives while the bridge waits for us; on a robot ~1 s
sync_tolerance_s: 0.01         # the bridge stamps every topic of a frame identically
sync_max_age_s: 1.0

pose:
  source: odometry             # or tf: map -> camera_frame
camera:                        # what CameraInfo does not say
  mount_height: 0.88
  min_depth: 0.5
  max_depth: 5.0

# Simulated backends: privileged stand-ins that read the simulator's world and semantic camera.
# On a robot use scorer {kind: blip2, weights: DIR} and detector {kind: grounded-sam, ...} (docs/robot.md).
perception:
  scorer: {kind: caption}
  detector: {kind: sim}
  embedder: {kind: minilm}
sim:                           # the same make_setup(...) call as the bridge: both see the same world at t
  houses: null                 # the bundled houses
  index: 0
  target: Book
  relocation: 1.0
  seed: 0
