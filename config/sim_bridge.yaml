# SPDX-License-Identifier: Apache-2.0
sim_bridge:
  ros__parameters:
    timestep: 0.0005  # MuJoCo physics step = servo period [s]
    control_period: 0.001  # command/state period [s]; a whole multiple of timestep
    publish_rate: 1000.0  # joint_states and /clock rate [Hz]; 1/(publish_rate*control_period) must be a whole number of control periods
    pacing: "realtime"  # 'realtime': wall-clock paced; 'lockstep': one control period per received command
    executor: "events"  # 'events': rclpy.experimental.EventsExecutor (falls back to 'single' if unavailable); 'single': SingleThreadedExecutor
    realtime: "off"  # auto: pin the process's threads to one CPU and run the executor thread SCHED_FIFO (the middleware's threads one priority below) where the system permits (a refusal is logged, never fatal), a 0.2 ms interpreter thread switch interval and the CPU idle latency realtime_idle_latency; off: the default scheduler
    realtime_priority: 80  # SCHED_FIFO priority with realtime: auto
    realtime_cpu: 0  # CPU for the executor thread with realtime: auto, an index into the CPUs the process may use (0 = the first, -1 = the last; the planner's: -1)
    realtime_idle_latency: 0  # [us] with realtime: auto, the CPU wake-up latency requested from the kernel (/dev/cpu_dma_latency, held while the node runs; needs root, a refusal is logged): 0 = idle CPUs poll instead of sleeping, so a tick never starts on a CPU waking up (costs power, and on a VM host CPU time); -1 = no request
    garbage_collection: "scheduled"  # scheduled: freeze start-up objects, automatic collection off, one collection per second between callbacks (no collector pause inside a tick); automatic: Python's default
    duration: 0.0  # stop cleanly after this much simulation time [s]; 0 runs until shut down
    joint_names: ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7"]  # joint names of joint_states and of the command order (URDF order)
    initial_pose: [0.0, -0.698131700798, 0.0, 1.570796326795, 0.0, 0.698131700798, 0.0]  # joint angles at start [rad] (default Flexiv's ROS initial pose [0,-40,0,90,0,40,0] deg)
    kp: [289.0, 673.0, 224.0, 373.0, 237.0, 232.0, 186.0]  # servo position gains [N m/rad] (Menagerie)
    kv: [61.0, 143.0, 36.0, 59.0, 13.0, 12.0, 9.9]  # servo velocity gains [N m s/rad] (Menagerie)
    armature: [3.17, 3.17, 1.38, 1.38, 0.13, 0.13, 0.13]  # rotor armature [kg m^2] (Menagerie)
    effort_limits: [123.0, 123.0, 64.0, 64.0, 39.0, 39.0, 39.0]  # total actuator torque limits [N m] (fact sheet)
    velocity_limits: [2.0944, 2.0944, 2.4435, 2.4435, 4.8869, 4.8869, 4.8869]  # commanded velocities are clipped to +-these [rad/s] (fact sheet)
    gravity_compensation: true  # servo adds gravity compensation
    sensor_noise_std: 0.0  # Gaussian noise std on reported positions [rad] and velocities [rad/s]
    noise_seed: 0  # seed of the measurement noise
    command_latency_steps: 0  # a command becomes active this many control periods after it is received
    command_timeout: 0.1  # hold (zero velocity, reference frozen) after this long without a command [s]
    lockstep_resend: 0.2  # lockstep: re-publish the latest state when no command came for this long [s, wall] (covers a lost best-effort state)
    log_enabled: true  # write an MCAP run log
    log_dir: "runs"  # directory of the MCAP run logs (created; relative to the working directory)
    log_compression: "zstd"  # MCAP chunk compression
    log_flush_period: 0.5  # close the MCAP chunk and flush at least this often [s, wall]
