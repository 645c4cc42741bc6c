# SPDX-License-Identifier: Apache-2.0
planner:
  ros__parameters:
    # solver
    scheme: "ptc"  # ZNN design formula: ptc (PTC-NT-FOZNN, eq. 12) or a comparison scheme of Table 2
    alpha: 0.5  # fractional order alpha of the PTC-NT-FOZNN (eq. 12)
    gamma: 2.0  # [1/s] gain factor gamma of the comparison schemes; cancels out of ptc (eq. 12) and has no effect there
    t_c: 0.1  # [s] predefined convergence time t_c
    r: 0.5  # activation power r, 0 < r < 1
    kappa: 0.5  # PTC stabiliser exponent kappa, 0 < kappa < 1
    zeta: 0.0  # noise-rejection gain zeta (paper: 5 x the noise bound)
    eps_fb: 1.0e-06  # perturbation epsilon of the Fischer-Burmeister function (eq. 4)
    noise_observer_gain: 0.0  # not in the paper: gain of the residual noise observer (0 = off)
    # task
    mu: 1.0  # [1/s] weight mu of the drift-free term psi = mu (theta - theta0)
    task_gain: 50.0  # [1/s] position feedback gain k of w_dot = w_d_dot + k (w_d - w); k / rate < 2
    # path
    path_kind: "clover"  # desired flange path (a new shape starts at the next cycle)
    path_size: 0.1  # [m] clover iota / circle radius / p2p distance along +x
    path_period: 10.0  # [s] cycle period (p2p: move time); a change keeps the phase
    path_tilt_deg: 30.0  # [deg] tilt of the path plane about the base x axis
    path_cycles: 1  # cycles to run, then stop with zero velocity (0 = forever)
    start_from: "measured"  # start pose theta0: the measured joint angles or start_pose
    start_pose: [0.0, -0.6981317007977318, 0.0, 1.5707963267948966, 0.0, 0.6981317007977318, 0.0]  # [rad] configured start pose (start_from: configured), joint1..joint7
    # limits
    joint_lower_limits: [-2.8099800957108707, -2.2951079663725436, -3.0106929596902186, -1.8675022996339325, -3.0106929596902186, -1.4398966328953218, -3.0106929596902186]  # [rad] joint-angle lower limits theta^-
    joint_upper_limits: [2.8099800957108707, 2.2951079663725436, 3.0106929596902186, 2.705260340591211, 3.0106929596902186, 4.581489286485115, 3.0106929596902186]  # [rad] joint-angle upper limits theta^+ (> lower)
    velocity_lower: [-0.65, -0.65, -0.65, -0.65, -0.65, -0.65, -0.65]  # [rad/s] joint-velocity lower bounds (<= 0); also the last-guard clamp
    velocity_upper: [0.65, 0.65, 0.65, 0.65, 0.65, 0.65, 0.65]  # [rad/s] joint-velocity upper bounds (> 0); also the last-guard clamp
    bound_kappa: 0.9  # kappa1 = kappa2 of the smoothed joint-limit buffer
    # safety
    state_timeout: 0.02  # [s] joint state older than this: zero velocity and hold
    max_tracking_error: 0.1  # [m] flange error that latches a zero-command fault (0 = off)
    # task
    feedback: "measured"  # joint angles the TVQP uses: the integrated command (the arm's servo tracks it) or the measured state
    latency_compensation: true  # predict the measured joint angles over the state's age with the commands published meanwhile (feedback: measured)
    # loop
    rate: 1000.0  # [Hz] control rate: one solver step per timer tick
    joint_names: ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7"]  # joint names of /joint_states and the command, mapped to URDF joint1..joint7
    use_events_executor: true  # spin with rclpy's EventsExecutor (lower latency)
    trigger: "timer"  # what starts a tick: the timer at rate, or each joint state (event-driven; needed for a lockstep simulator)
    diagnostics_rate: 2.0  # [Hz] rate of /diagnostics
    # output
    velocity_controller_topic: ""  # also publish std_msgs/Float64MultiArray velocities here (JointGroupVelocityController commands; empty = off)
    position_controller_topic: ""  # also publish std_msgs/Float64MultiArray integrated reference positions here (JointGroupPositionController commands, e.g. flexiv_ros2's forward_position_controller/commands; empty = off)
    trajectory_controller_topic: ""  # also publish trajectory_msgs/JointTrajectory here (joint_trajectory_controller, e.g. rizon_arm_controller/joint_trajectory; a zero stamp: start now; empty = off)
    trajectory_horizon: 0.005  # [s] time_from_start of the JointTrajectory's one point (positions extrapolated to it with the commanded velocity); longer than the largest gap between two planner ticks, so the controller never reaches the end between them
    joint_prefix: ""  # prefix of the joint names on joint_states and in the JointTrajectory's joint_names (flexiv_ros2's ${prefix}joint1..; empty = none)
    # experiments
    noise: "none"  # noise injected into the ZNN dynamics (experiments; none, constant:C, sine:A, paper-robot[:SEED])
    # limits
    command_guard: "flat"  # last clamp of the solver's command: the flat velocity limits, the smoothed bounds of the TVQP, or none
    # experiments
    init: "reference"  # initial network state z(0): the QP reference or zeros
