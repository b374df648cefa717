# Parameters of the tlp_planner node for the Franka Emika Panda: every parameter at its
# default, as tlp_planner_ros/ros/parameters.yaml declares it (a test keeps them equal).
#
#   tlp_planner_node --ros-args --params-file config/franka.yaml
#
# Limits are the robot's own: velocity and torque are the URDF's ('model': 2.175 rad/s on
# joints 1-4, 2.61 rad/s on 5-7; 87 N m on joints 1-4, 12 N m on 5-7), acceleration and jerk
# Franka's published limits (config/panda_joint_limits.yaml), from the Franka Control
# Interface documentation, "Robot and interface specifications", section "Limits for Panda":
# https://frankaemika.github.io/docs/control_parameters.html. The paper's case study
# (25 N m, 40 rad/s^3) is config/examples/paper_franka.yaml. Each limit is one number, one
# number per joint, 'model' (the URDF's; velocity and torque) or 'none' (unlimited; not
# velocity).
tlp_planner:
  ros__parameters:
    # Robot (read-only): '' is the Panda of example-robot-data.
    urdf_path: ''
    joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
                  panda_joint6, panda_joint7]
    base_frame: ''                      # poses of Cartesian requests: '' is panda_link0
    end_effector_frame: panda_hand_tcp
    limits:
      velocity: model                   # the URDF's
      acceleration: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
      jerk: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
      torque: model                     # the URDF's effort limits
      feedrate: 0.0                     # limit on |qd|; 0 for none
    # A MoveIt joint_limits.yaml (has_velocity_limits/max_velocity, ...) overriding the above
    # for the joints it limits; '' for none.
    joint_limits_file: ''
    # Planning.
    method: tlp                         # tlp, lp, second-order
    grid_points: 1000
    max_grid_points: 20000
    max_waypoints: 10000
    ilm_steps: 10
    between_grid_points: true           # also hold the limits between grid points (false: at them only)
    refine_rounds: 3                    # replan on a refined grid, then add rows, where the samples exceed a limit by > 0.2 % (0: never)
    reject_excess: 0.05                 # a plan still over a limit by more than this on its samples is INFEASIBLE (0: warn only)
    oscillation_tolerance: 0.01
    interpolation_rate: 1000.0          # Hz: trajectory samples and the command stream
    # Topic-driven replanning.
    replan_lead_time: 0.5               # s: the new plan starts at the first grid node after now + this
    replan_grid_points: 250             # grid of a replan from the moving state (0: grid_points), so that it is ready in time
    replan_blend_time: 0.2              # s: the new path keeps the old geometry this long
    replan_blend_attempts: 4            # an infeasible replan is retried with the blend doubled
    max_planning_time: 10.0             # s: a plan (service, idle topic request) still running after this long stops with TIMEOUT (0: no limit)
    max_trajectory_points: 600000       # a request whose trajectory would have more points (10 min at 1 kHz) is refused before sampling
    chunk_waypoints: 500                # a joint path on the topic with more waypoints is planned in windows, published in chunks (0: never)
    chunk_window_points: 2000           # grid points per window of such a path
    chunk_start_margin: 1.25            # start once the motion planned covers this x planning's lag
    # Where the arm is: the plan in force while one executes, else the latest JointState if
    # fresh, else the end of the last trajectory.
    start_tolerance: 0.01               # rad: an idle topic request's first point must be this close to the arm, per joint
    start_from_arm: false               # true: a first point farther away is reached from the arm (false: refused)
    joint_state_timeout: 1.0            # s: the latest JointState is where an idle arm is if at most this old
    stream_commands: false              # publish the setpoint on command_topic
    # Inverse kinematics of Cartesian requests.
    ik:
      position_tolerance: 1.0e-5
      orientation_tolerance: 1.0e-4
      max_iterations: 200
      damping: 1.0e-6
      max_joint_jump: 0.5
      max_step_translation: 0.02
      max_step_rotation: 0.1
    # Interfaces (read-only).
    service_name: ~/plan
    joint_path_topic: ~/joint_path
    cartesian_path_topic: ~/cartesian_path
    trajectory_topic: ~/trajectory
    status_topic: ~/status
    command_topic: ~/command
    joint_states_topic: joint_states
