# shaker_twin defaults: the geometry of Korendiy et al. (2025), section 3, and its 10 Hz point.
# SI units (REP 103): metres, radians, seconds, Hz; g-levels in multiples of g0. Use a copy with
# --ros-args --params-file FILE (nodes) or --params-file FILE (shaker_twin's commands). Names,
# units, ranges and meanings come from the schemas in shaker_twin.model (geometry, drive, limits)
# and shaker_twin.nodes.kinematics; test_params_file.py keeps this file equal to them. Limits
# not listed have none (a minimum of 0, a maximum of infinity).
/**:
  ros__parameters:
    geometry:
      l_oa: 0.002      # crank OA
      l_ab: 0.2612     # connecting rod AB
      l_bc: 0.0        # hinge C behind hinge B on the lower tray (0: coincident)
      l_cf: 0.0728     # rocker arm CF
      l_bb1: 0.0728    # radius of B's path about the virtual pivot B1 (= l_cf)
      l_kf: 0.0904     # rocker arm KF
      l_lq: 0.285      # upper guide LQ
      x_b1: 0.2132     # virtual pivot B1 (= F + (l_bc, 0))
      y_b1: 0.1627
      x_f: 0.2132      # fixed rocker pivot F
      y_f: 0.1627
      x_l: 0.1382      # fixed upper-guide pivot L
      y_l: 0.1627
      branch: lower    # solution of eq. (4): lower reproduces the paper, upper is the other
    trays:                   # masses: EXAMPLE values with load (the paper gives none)
      lower:                 # decks and screens: a LABORATORY set-up (the paper gives none;
        deck_angle: 0.0      #   shaker_twin/model/material/properties.py says why these)
        mass: 6.0            # kg
        deck: {length: 0.6, width: 0.2}                         # m
        screen: {kind: none, aperture: 0.0, open_area: 0.0}     # plain
      intermediate:
        deck_angle: 0.0      # rad, rising along +x; the attitude in each pose
        mass: 4.0
        deck: {length: 0.6, width: 0.2}
        screen: {kind: slot, aperture: 0.003, open_area: 0.4}    # rod deck, 3 mm gaps (why not
                                                                #   holes: properties.py)
      upper:
        deck_angle: 0.0
        mass: 2.0
        deck: {length: 0.6, width: 0.2}
        screen: {kind: slot, aperture: 0.006, open_area: 0.5}    # rod deck, 6 mm gaps
    links:                   # uniform slender rods; 0 leaves a link out of the dynamics
      connecting_rod: {mass: 0.0}    # kg, AB
      rocker: {mass: 0.0}            # kg, C-F-K
      upper_guide: {mass: 0.0}       # kg, LQ
      crank: {inertia: 0.0}          # kg m^2, crank, rotor and flywheel about O
    feed:
      rate: 0.02             # kg/s onto the upper tray's feed end (72 kg/h); settable live
    material:                # an EXAMPLE crushed quartz-like material, 0.5 to 10 mm
      sizes: [0.0005, 0.0008, 0.0012, 0.0016, 0.002, 0.0025, 0.0032, 0.004, 0.005, 0.0063, 0.008, 0.01]
      mass_fractions: [0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.11, 0.11, 0.1, 0.1, 0.09]
      particle_density: 2650.0   # kg/m^3
      bulk_density: 1500.0       # kg/m^3, loose
      friction: 0.5          # Coulomb coefficient on the decks (static = kinetic): the point mass
      rolling_friction: 1.0  # rolling resistance mu_r; >= friction: never rolls (calibrate_material)
      restitution: 0.0       # a landing's bounce, as a drop test measures it (0: plastic)
      blinding: 2.0          # open area lodged particles take (fitted to DEM; 0: openings free)
      percolation_time: 0.4  # s to sift down one layer to the screen (fitted to DEM; 0: at once)
      stratification: 0.6    # how sorted by size at the screen (fitted to DEM; 0: mixed, 1: fines first)

crank_driver:
  ros__parameters:
    frequency_hz: 10.0       # the paper's operating point; settable at run time (0..50)
    ramp_time_s: 2.0         # half-cosine ramp to a new frequency, also from rest
    publish_rate_hz: 1000.0
    sweep:                   # run-up test: ramp to start_hz, sweep to stop_hz, hold
      start_hz: 0.0
      stop_hz: 0.0
      duration_s: 0.0        # 0: no sweep, run at frequency_hz
    hold: false              # true: at rest, nothing published, until set false

kinematics:
  ros__parameters:
    frame_id: machine_frame
    marker_rate_hz: 30.0
    crank_acceleration_window_s: 0.02   # least-squares fit of omega that estimates epsilon
    crank_max_gap_s: 0.1                # a longer gap restarts that fit
    crank_reset_after_s: 1.0            # a stamp this much older than the last: clock restart
    crank_max_frequency_hz: 100.0       # a faster crank sample is dropped as implausible
    crank_position_window_s: 0.05       # position-only encoder: parabola fit for omega, epsilon
    crank:                              # a real encoder (README, "Running beside a rig")
      joint: crank                      # the JointState entry that is the crank
      direction: 1                      # phi = direction x position + angle_offset (1 or -1)
      angle_offset: 0.0                 # rad: the paper's phi at the encoder's zero

monitor:
  ros__parameters:
    window_s: 1.0            # peak window when the crank is slower than 1 Hz or unknown
    stale_timeout_s: 0.5
    limits:                  # why these bands: shaker_twin/model/limits.py and the README
      hysteresis: 0.05
      lower:
        horizontal_g: {warn_max: 2.5, error_max: 4.0}
        vertical_g: {warn_max: 1.5, error_max: 2.5}
      intermediate:
        horizontal_g: {warn_max: 2.5, error_max: 4.0}
        vertical_g: {warn_max: 1.5, error_max: 2.5}
      upper:
        horizontal_g: {warn_max: 4.0, error_max: 6.0}
        vertical_g: {warn_max: 2.0, error_max: 3.0}
        throw_number: {warn_min: 1.0}
      drive:                 # no torque or power limits by default (the masses are examples)
        crank_torque: {hysteresis: 0.01}     # N m; add warn_max / error_max for your drive
        drive_power: {hysteresis: 0.5}       # W
      rig:                   # a rig's accelerometers against the twin (README, "Running beside a rig")
        amplitude_error: {warn_max: 0.05, error_max: 0.1, hysteresis: 0.01}  # |rig/twin - 1|
        phase_lag_ms: {warn_max: 2.0, error_max: 5.0, hysteresis: 0.3}       # ms
      twin:                  # the twin's own lag, on "monitor: twin" (never a tray's fault)
        hysteresis: 0.1                          # s
        trays_behind_s: {warn_max: 0.5}          # the trays' accelerations behind the crank
        check_late_s: {warn_max: 0.5}            # the monitor's own checks late
    crank:
      joint: crank           # the crank's JointState entry (the monitor reads its speed)
    rig:
      window_cycles: 4       # crank cycles of the first-harmonic comparison
      expected_rate_hz: 1000.0   # the accelerometers' rate (0: not checked)
      lower:                 # frame_id expected; mounting used where the messages mark the
        frame_id: lower_imu  # orientation unknown (roll, pitch, yaw in machine_frame, rad)
        mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}
      intermediate:
        frame_id: intermediate_imu
        mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}
      upper:
        frame_id: upper_imu
        mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}

rig:                         # the simulated rig (ros2 run shaker_twin rig; bringup --rig-sim)
  ros__parameters:
    frequency_hz: 10.0
    ramp_time_s: 2.0
    publish_rate_hz: 1000.0  # encoder and accelerometer samples, on one clock
    hold: false              # true: at rest, nothing published, until set false
    encoder_counts: 4096
    encoder_velocity: false  # most encoders report the position only
    imu_noise_mps2: 0.05
    unknown_orientation: false
    crank:                   # how its encoder is mounted (as the kinematics node reads it)
      joint: crank
      direction: 1
      angle_offset: 0.0
    fault:                   # settable at run time: ros2 param set /rig fault.upper.lag_ms 3.0
      lower: {amplitude_error: 0.0, lag_ms: 0.0}
      intermediate: {amplitude_error: 0.0, lag_ms: 0.0}
      upper: {amplitude_error: 0.0, lag_ms: 0.0}
    rig:                     # its accelerometers' mountings in machine_frame (rad)
      lower: {mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}}
      intermediate: {mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}}
      upper: {mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}}

material:
  ros__parameters:
    motion_source: twin      # twin: the linkage's motion; rig: scaled to rig/<tray>/imu
    update_rate_hz: 2.0      # material figures and statuses
    motion_timeout_s: 1.0    # the crank (or a rig's tray) unheard this long: STALE
    crank:
      joint: crank           # the crank's JointState entry (its speed is the trays')
    rig:                     # with motion_source rig: the accelerometers, as the monitor's
      lower: {frame_id: lower_imu, mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}}
      intermediate: {frame_id: intermediate_imu, mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}}
      upper: {frame_id: upper_imu, mounting: {roll: 0.0, pitch: 0.0, yaw: 0.0}}

foxglove_server:             # bringup --foxglove [PORT]; ros2 run shaker_twin foxglove_server
  ros__parameters:
    host: 127.0.0.1          # this machine only; 0.0.0.0: anyone on its networks can watch
    port: 8765
    max_rate_hz: 100.0       # the 1 kHz streams, thinned for the viewer (newest per tick)
