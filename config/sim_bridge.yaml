# SPDX-License-Identifier: Apache-2.0
# sim_bridge parameters (generated from sim_bridge/params.py: python -m sim_bridge.params --yaml)
sim_bridge:
  ros__parameters:
    # MuJoCo physics step = servo period [s]
    timestep: 0.0005
    # command/state period [s]; a whole multiple of timestep
    control_period: 0.001
    # joint_states and /clock rate [Hz]; 1/(publish_rate*control_period) must be a whole number of control periods
    publish_rate: 1000.0
    # 'realtime': wall-clock paced; 'lockstep': one control period per received command
    pacing: "realtime"
    # 'events': rclpy.experimental.EventsExecutor (falls back to 'single' if unavailable); 'single': SingleThreadedExecutor
    executor: "events"
    # stop cleanly after this much simulation time [s]; 0 runs until shut down
    duration: 0.0
    # joint names of joint_states and of the command order (URDF order)
    joint_names: ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7"]
    # joint angles at start [rad] (default Flexiv's ROS initial pose [0,-40,0,90,0,40,0] deg)
    initial_pose: [0.0, -0.698131700798, 0.0, 1.570796326795, 0.0, 0.698131700798, 0.0]
    # servo position gains [N m/rad] (Menagerie)
    kp: [289.0, 673.0, 224.0, 373.0, 237.0, 232.0, 186.0]
    # servo velocity gains [N m s/rad] (Menagerie)
    kv: [61.0, 143.0, 36.0, 59.0, 13.0, 12.0, 9.9]
    # rotor armature [kg m^2] (Menagerie)
    armature: [3.17, 3.17, 1.38, 1.38, 0.13, 0.13, 0.13]
    # total actuator torque limits [N m] (fact sheet)
    effort_limits: [123.0, 123.0, 64.0, 64.0, 39.0, 39.0, 39.0]
    # commanded velocities are clipped to +-these [rad/s] (fact sheet)
    velocity_limits: [2.0944, 2.0944, 2.4435, 2.4435, 4.8869, 4.8869, 4.8869]
    # servo adds gravity compensation
    gravity_compensation: true
    # Gaussian noise std on reported positions [rad] and velocities [rad/s]
    sensor_noise_std: 0.0
    # seed of the measurement noise
    noise_seed: 0
    # a command becomes active this many control periods after it is received
    command_latency_steps: 0
    # hold (zero velocity, reference frozen) after this long without a command [s]
    command_timeout: 0.1
    # lockstep: re-publish the latest state when no command came for this long [s, wall] (covers a lost best-effort state)
    lockstep_resend: 0.2
    # write an MCAP run log
    log_enabled: true
    # directory of the MCAP run logs (created; relative to the working directory)
    log_dir: "runs"
    # MCAP chunk compression
    log_compression: "zstd"
    # close the MCAP chunk and flush at least this often [s, wall]
    log_flush_period: 0.5
