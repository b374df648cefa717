# The parameters of the tlp_planner node, in the order they are declared.
#
# The node declares every parameter from this table (type, default, description, range,
# read-only), checks every value against it at start-up and at run time (a bad change is
# rejected with the reason), and the parameter table of README.md is generated from it:
#
#   python -m tlp_planner_ros.ros.parameters --markdown
#
# A group (limits, ik) holds parameters named group.name, as in a parameter file. A
# parameter has:
#   type           string, string_array, bool, int, double, or limit (one number for every
#                  joint, one number per joint, or one of its keywords)
#   default_value  its default for the bundled Panda
#   other_robots   its default for any other robot (a urdf_path, or other joint_names), if
#                  that differs
#   description    one line, for the descriptor and the README
#   read_only      true: set at start-up only
#   validation     bounds: [low, high] (inclusive; the descriptor's range), gt / lt
#                  (strictly greater / less), one_of: [...], not_empty: true,
#                  at_most: PARAMETER (no more than that parameter's value),
#                  zero_or_at_least: N (0, or from N on), keywords: [...] (limit: the words
#                  it takes: 'model' is the URDF's limit, 'none' no limit)
#
# Any value may be {from: MODULE.NAME}, a constant of this package (MODULE relative to
# tlp_planner_ros): a default that the planner's options own is taken from them, never
# restated here.

urdf_path:
  type: string
  default_value: ''
  description: URDF of the robot; '' is the Panda of example-robot-data
  read_only: true
joint_names:
  type: string_array
  default_value: {from: core.robot.model.PANDA_ARM_JOINTS}
  description: controlled joints, in model order (others are locked at neutral)
  read_only: true
base_frame:
  type: string
  default_value: ''
  description: frame of Cartesian poses; '' is the model's root link (panda_link0)
  read_only: true
end_effector_frame:
  type: string
  default_value: panda_hand_tcp
  other_robots: ''
  description: frame that Cartesian poses place (a frame of the model)
limits:
  velocity:
    type: limit
    default_value: model
    description: joint velocity limits [rad/s] ('model' is the URDF's), capped by the URDF's
    validation: {keywords: [model]}
  acceleration:
    type: limit
    default_value: {from: core.robot.model.PANDA_ACCELERATION}
    other_robots: none
    description: joint acceleration limits [rad/s^2]
    validation: {keywords: [none]}
  jerk:
    type: limit
    default_value: {from: core.robot.model.PANDA_JERK}
    other_robots: none
    description: joint jerk limits [rad/s^3]
    validation: {keywords: [none]}
  torque:
    type: limit
    default_value: model
    description: joint torque limits [N m], capped by the URDF's effort limits ('model')
    validation: {keywords: [model, none]}
  feedrate:
    type: double
    default_value: 0.0
    description: limit on the norm of the joint velocity vector [rad/s]; 0 for none
    validation: {bounds: [0.0, 1.0e+6]}
joint_limits_file:
  type: string
  default_value: ''
  description: MoveIt joint_limits.yaml whose has_*_limits/max_* override limits.*; '' none
method:
  type: string
  default_value: {from: core.planner.PlannerOptions.method}
  description: planning method
  validation: {one_of: {from: core.planner.METHODS}}
grid_points:
  type: int
  default_value: {from: core.problem.PlanningProblem.grid_points}
  description: grid points along the path (requests may override)
  validation:
    bounds: [{from: core.planner.MIN_GRID_POINTS}, {from: core.planner.MAX_GRID_POINTS}]
    at_most: max_grid_points
max_grid_points:
  type: int
  default_value: 20000
  description: largest grid a request may ask for (bounds planning time and memory)
  validation:
    bounds: [{from: core.planner.MIN_GRID_POINTS}, {from: core.planner.MAX_GRID_POINTS}]
max_waypoints:
  type: int
  default_value: 10000
  description: largest number of waypoints or poses per request
  validation: {bounds: [2, 1000000]}
ilm_steps:
  type: int
  default_value: {from: core.planner.PlannerOptions.ilm_steps}
  description: ILM steps M of Algorithm 1
  validation: {bounds: [1, 1000]}
between_grid_points:
  type: bool
  default_value: {from: core.planner.PlannerOptions.between_grid_points}
  description: 'also hold every limit between the grid points (false: at the grid points
    only, as the paper)'
refine_rounds:
  type: int
  default_value: {from: core.planner.PlannerOptions.refine_rounds}
  description: 'rounds each of grid refinement and of rows at the samples where they exceed
    a limit by more than 0.2 % (method tlp with between_grid_points; 0: none)'
  validation: {bounds: [0, 10]}
reject_excess:
  type: double
  default_value: {from: core.planner.PlannerOptions.reject_excess}
  description: 'a plan (method tlp with between_grid_points) whose samples still exceed a
    limit by more than this fraction is answered INFEASIBLE (0: never, it is returned with a
    warning)'
  validation: {bounds: [0.0, 10.0]}
oscillation_tolerance:
  type: double
  default_value: {from: core.planner.PlannerOptions.oscillation_tolerance}
  description: feedrate oscillation tolerance (fraction of the feedrate limit)
  validation: {gt: 0.0, lt: 1.0}
interpolation_rate:
  type: double
  default_value: {from: core.planner.PlannerOptions.sample_rate}
  description: sample rate of returned/published trajectories and of ~/command [Hz]
  validation: {bounds: [1.0, 10000.0]}
replan_lead_time:
  type: double
  default_value: 0.5
  description: a topic replan starts at the first grid node after now + this [s]
  validation: {bounds: [0.001, 60.0]}
replan_grid_points:
  type: int
  default_value: 250
  description: 'grid points of a topic replan from the moving state, so that it is ready
    before the splice (0: grid_points)'
  validation:
    bounds: [0, {from: core.planner.MAX_GRID_POINTS}]
    zero_or_at_least: {from: core.planner.MIN_GRID_POINTS}
    at_most: max_grid_points
replan_blend_time:
  type: double
  default_value: {from: online.requests.Blend.time}
  description: after the splice, the new path keeps the old geometry this long [s]
  validation: {bounds: [0.0, 10.0]}
replan_blend_attempts:
  type: int
  default_value: {from: online.requests.Blend.attempts}
  description: a replan that is infeasible is tried again with the blend time doubled, this
    many attempts in all
  validation: {bounds: [1, 20]}
max_planning_time:
  type: double
  default_value: 10.0
  description: 'a plan (service or idle topic request) still running after this long stops
    with TIMEOUT [s] (0: no limit); a replan stops at its splice instant'
  validation: {bounds: [0.0, 3600.0]}
max_trajectory_points:
  type: int
  default_value: 600000
  description: 'largest trajectory a request may produce, in points at interpolation_rate;
    a longer one is refused before it is sampled'
  validation: {bounds: [2, 100000000]}
chunk_waypoints:
  type: int
  default_value: {from: online.chunks.ChunkOptions.min_waypoints}
  description: 'an idle topic request with more waypoints or poses is published in chunks,
    window by window (0: never)'
  validation: {bounds: [0, 1000000]}
chunk_window_points:
  type: int
  default_value: {from: core.windows.WindowOptions.window_points}
  description: 'grid points per window of a path published in chunks (the first is
    smaller, for an early first chunk)'
  validation: {bounds: [16, 200000]}
chunk_start_margin:
  type: double
  default_value: {from: online.chunks.ChunkOptions.start_margin}
  description: 'a long path starts once the motion planned covers this times the lag that
    planning the rest will build (0: only the next window); a late chunk stops the arm where
    the one before ends'
  validation: {bounds: [0.0, 100.0]}
start_tolerance:
  type: double
  default_value: 0.01
  description: 'an idle topic request starts where the arm is: its first point must be this
    close to it, per joint [rad]'
  validation: {bounds: [0.0, 6.3]}
start_from_arm:
  type: bool
  default_value: false
  description: 'an idle topic request whose first point is farther than start_tolerance from
    the arm starts at the arm and goes through every given point (false: it is refused)'
joint_state_timeout:
  type: double
  default_value: 1.0
  description: the latest JointState is where an idle arm is only if it is at most this old
    [s]
  validation: {bounds: [0.001, 3600.0]}
stream_commands:
  type: bool
  default_value: false
  description: publish the current setpoint on the command topic at interpolation_rate
ik:
  position_tolerance:
    type: double
    default_value: {from: core.robot.ik.IKOptions.position_tolerance}
    description: IK position tolerance [m]
    validation: {bounds: [1.0e-9, 0.1]}
  orientation_tolerance:
    type: double
    default_value: {from: core.robot.ik.IKOptions.orientation_tolerance}
    description: IK orientation tolerance [rad]
    validation: {bounds: [1.0e-9, 0.5]}
  max_iterations:
    type: int
    default_value: {from: core.robot.ik.IKOptions.max_iterations}
    description: IK iterations per tracking step
    validation: {bounds: [1, 100000]}
  damping:
    type: double
    default_value: {from: core.robot.ik.IKOptions.damping}
    description: lambda^2 of the damped least-squares step
    validation: {bounds: [0.0, 1.0]}
  max_joint_jump:
    type: double
    default_value: {from: core.robot.ik.IKOptions.max_joint_jump}
    description: largest joint change of one IK tracking step [rad] (no branch flips)
    validation: {bounds: [1.0e-6, 6.3]}
  max_step_translation:
    type: double
    default_value: {from: core.robot.ik.IKOptions.max_step_translation}
    description: Cartesian tracking step between poses [m]
    validation: {bounds: [1.0e-6, 1.0]}
  max_step_rotation:
    type: double
    default_value: {from: core.robot.ik.IKOptions.max_step_rotation}
    description: rotation tracking step between poses [rad]
    validation: {bounds: [1.0e-6, 3.2]}
service_name:
  type: string
  default_value: ~/plan
  description: PlanTrajectory service
  read_only: true
  validation: {not_empty: true}
joint_path_topic:
  type: string
  default_value: ~/joint_path
  description: JointTrajectory requests (replanned from the moving state)
  read_only: true
  validation: {not_empty: true}
cartesian_path_topic:
  type: string
  default_value: ~/cartesian_path
  description: nav_msgs/Path requests
  read_only: true
  validation: {not_empty: true}
trajectory_topic:
  type: string
  default_value: ~/trajectory
  description: planned JointTrajectory output
  read_only: true
  validation: {not_empty: true}
status_topic:
  type: string
  default_value: ~/status
  description: std_msgs/String JSON status of topic requests
  read_only: true
  validation: {not_empty: true}
command_topic:
  type: string
  default_value: ~/command
  description: one-point JointTrajectory setpoint stream
  read_only: true
  validation: {not_empty: true}
joint_states_topic:
  type: string
  default_value: joint_states
  description: "sensor_msgs/JointState: start of Cartesian topic requests when idle; '' off"
  read_only: true
