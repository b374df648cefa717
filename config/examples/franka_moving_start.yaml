# Franka Panda: a joint-space sweep that starts while the arm is already moving
# (velocity and acceleration at the first waypoint) and ends moving slowly.
# Plan it offline with:  tlp_plan config/examples/franka_moving_start.yaml
name: franka_moving_start
robot: franka_panda
waypoints:
  - [-1.0, -0.1, 0.4, -1.3, -0.3, 1.2, 0.3]
  - [-0.4, 0.0, 0.1, -0.9, 0.3, 1.5, 0.8]
  - [0.3, -0.2, -0.3, -1.5, 0.6, 1.9, 1.2]
  - [0.8, 0.0, -0.5, -1.0, 0.2, 1.6, 0.6]
  - [1.1, -0.2, -0.2, -1.6, -0.4, 1.3, -0.2]
start:
  velocity: [0.30, 0.05, -0.15, 0.20, 0.30, 0.15, 0.25]
  acceleration: [0.5, 0.0, -0.2, 0.3, 0.4, 0.2, 0.3]
goal:
  velocity: [0.05, -0.02, 0.03, -0.06, -0.06, -0.03, -0.08]
  acceleration: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
limits:
  # the paper's case study: |tau| <= 25 N m (capped by the model's effort limits: 12 N m on
  # joints 5-7), jerk 40 rad/s^3; velocity limits come from the model
  acceleration: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
  jerk: 40.0
  torque: [25.0, 25.0, 25.0, 25.0, 12.0, 12.0, 12.0]
grid_points: 1000
method: tlp
