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
    path_kind: "clover"  # desired flange path (a new shape starts at the next cycle); target: follow the target topics through the reference filter (target_* parameters)
    path_size: 0.1  # [m] clover iota / circle radius / p2p distance along +x
    path_period: 10.0  # [s] cycle period (p2p: move time); a change keeps the phase
    path_tilt_deg: 30.0  # [deg] tilt of the path plane about the base x axis
    path_cycles: 1  # cycles to run, then stop with zero velocity (0 = forever)
    start_from: "measured"  # start pose theta0: the measured joint angles or start_pose
    start_pose: [0.0, -0.6981317007977318, 0.0, 1.5707963267948966, 0.0, 0.6981317007977318, 0.0]  # [rad] configured start pose (start_from: configured), joint1..joint7
    # limits
    joint_lower_limits: [-2.8099800957108707, -2.2951079663725436, -3.0106929596902186, -1.8675022996339325, -3.0106929596902186, -1.4398966328953218, -3.0106929596902186]  # [rad] joint-angle lower limits theta^-
    joint_upper_limits: [2.8099800957108707, 2.2951079663725436, 3.0106929596902186, 2.705260340591211, 3.0106929596902186, 4.581489286485115, 3.0106929596902186]  # [rad] joint-angle upper limits theta^+ (> lower)
    velocity_lower: [-0.65, -0.65, -0.65, -0.65, -0.65, -0.65, -0.65]  # [rad/s] joint-velocity lower bounds (<= 0, at least -hardware limit per joint: 2.0944, 2.0944, 2.4435, 2.4435, 4.8869 x 3); also the last-guard clamp
    velocity_upper: [0.65, 0.65, 0.65, 0.65, 0.65, 0.65, 0.65]  # [rad/s] joint-velocity upper bounds (> 0, at most the hardware limit per joint: 2.0944, 2.0944, 2.4435, 2.4435, 4.8869 x 3); also the last-guard clamp
    bound_kappa: 0.9  # kappa1 = kappa2 of the smoothed joint-limit buffer
    # safety
    state_timeout: 0.02  # [s] joint state older than this: zero velocity and hold
    max_tracking_error: 0.1  # [m] flange error that latches a zero-command fault (0 = off)
    plausibility_margin: 0.1  # [rad] a joint reading further than this outside its limits (the wider of joint_*_limits and the URDF's hard limits) is implausible: zero command
    plausibility_time_tolerance: 0.02  # [s] a joint may move from the last plausible reading by at most its hardware velocity x (stamp interval + this); more is implausible: zero command
    implausible_latch_ticks: 10  # this many implausible ticks in a row latch the zero command until ~/restart
    command_watchdog_periods: 50.0  # steady-clock watchdog: no command for this many control periods (ticks stopped, e.g. use_sim_time without /clock) while the last one moved: publish zero
    # task
    feedback: "measured"  # joint angles the TVQP uses: the integrated command (the arm's servo tracks it) or the measured state
    latency_compensation: true  # predict the measured joint angles over the state's age with the commands published meanwhile (feedback: measured)
    time_scaling: true  # slow the path down when it is faster than the joint limits allow: the path rate s_dot in [0, 1] is a variable of the TVQP, the flange stays on the curve and the cycle takes longer (status path_rate, reason time_scaled); false: eq. 21, whose task equality has no solution on such a path (the tracking fault stops the arm)
    # loop
    rate: 1000.0  # [Hz] control rate: one solver step per timer tick
    joint_names: ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7"]  # joint names of /joint_states and the command, mapped to URDF joint1..joint7
    use_events_executor: true  # spin with rclpy's EventsExecutor (lower latency)
    trigger: "timer"  # what starts a tick: the timer at rate, or each joint state (event-driven, one tick per stamp; needed for a lockstep simulator)
    diagnostics_rate: 2.0  # [Hz] rate of /diagnostics
    telemetry_rate: 0.0  # [Hz] rate of the status vector and the flange points (0 = every tick, what the run report's loop-timing and tracking plots use; lower it to leave only the command on the hot path; the status still comes at the first tick that takes up a new live target)
    realtime: "off"  # auto: pin the process's threads to one CPU and run the executor thread SCHED_FIFO (the middleware's threads one priority below) where the system permits (a refusal is logged, never fatal), a 0.2 ms interpreter thread switch interval and the CPU idle latency realtime_idle_latency; off: the default scheduler
    realtime_priority: 80  # SCHED_FIFO priority with realtime: auto
    realtime_cpu: -1  # CPU for the executor thread with realtime: auto, an index into the CPUs the process may use (0 = the first, -1 = the last; the simulator's default is the first)
    realtime_idle_latency: 0  # [us] with realtime: auto, the CPU wake-up latency requested from the kernel (/dev/cpu_dma_latency, held while the node runs; needs root, a refusal is logged): 0 = idle CPUs poll instead of sleeping, so a tick never starts on a CPU waking up (costs power, and on a VM host CPU time); -1 = no request
    garbage_collection: "scheduled"  # scheduled: freeze start-up objects, automatic collection off, one collection per second between callbacks (no collector pause inside a tick); automatic: Python's default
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
    position_guard_periods: 10.0  # last guard on joint positions, whatever command_guard: every command is clipped so that joint + velocity x this many control periods stays within the joint limits
    # experiments
    init: "reference"  # initial network state z(0): the QP reference or zeros
    # task
    task: "position"  # equality rows: the flange position (eq. 21, m = 3) or the full pose (m = 6: orientation rows with the log-map error); structural (the network's size)
    # target
    target_max_velocity: 0.25  # [m/s] reference filter of the live target: bound on |w_d_dot|
    target_max_acceleration: 1.0  # [m/s^2] reference filter: bound on |w_d_ddot| (a target jump gives no velocity step)
    target_max_angular_velocity: 0.6  # [rad/s] reference filter: bound on |omega_d| (pose targets)
    target_max_angular_acceleration: 3.0  # [rad/s^2] reference filter: bound on |omega_d_dot| (pose targets)
    target_bandwidth: 20.0  # [1/s] reference filter: double pole lambda of its linear (critically damped) region
    target_extrapolation: 0.05  # [s] a target is extrapolated with its velocity estimate over at most this age; older, its last value is held (a paused or ended stream is not run past)
    target_timeout: 0.5  # [s] a target older than this is held (its last value, zero velocity)
    target_reach_min: 0.2  # [m] workspace shell about the shoulder (joint 2): targets nearer are projected onto it
    target_reach_max: 0.85  # [m] workspace shell about the shoulder: targets farther are projected onto it
    target_leash: 0.05  # [m] how far the filter input may lead the measured flange when the arm cannot follow
    target_angular_leash: 0.3  # [rad] how far the filter's orientation input may lead the measured flange orientation
