# The RTHS benchmark problem of Silva, Gomez, Ozdagli, Dyke and Spencer (2020), Mech. Syst. Signal
# Process., "Benchmark control problem for real-time hybrid simulation": its linear (phase I) problem,
# building case 1, El Centro at 40 %. BENCH marks a value read from the benchmark's public MATLAB
# files (its parameter script: fs, sensor noise, converters, transfer system and uncertainty, the
# reference structure); CHOSEN a stand-in of ours. `riac run --params benchmark` runs it offline.
/**:
  ros__parameters:
    sample_rate: 4096.0                           # Hz (BENCH: fs = 4096)
    seed: 1                                       # random seed of every noise source (runs repeat exactly)
    timing:
      mode: lockstep                              # lockstep (deterministic) or realtime (wall clock)
      late_fault_steps: 256                       # CHOSEN: realtime, 62.5 ms of late force, or of any silent input, is a
                                                  # fault (the reference target's horizon N_p + N_h); this host stalls
                                                  # 50-150 ms now and then (DESIGN.md); on a real-time host use 16 (N_p)
    # The interlock keys sit in /** so that the one set of limits reaches both the simulated `actuator` node and the
    # hardware `bridge` node (each schema takes the wildcard keys it knows; other nodes ignore them).
    # Keep the stroke and force interlocks inside the actuator's own limits.* (the velocity interlock may lie above
    # the valve's flow limit: the valve then saturates, and the run reports it) (actuator section: stroke 0.125 m CHOSEN,
    # velocity 0.09 m/s INFERRED, force 2.5e+5 N CHOSEN).
    interlock:
      stroke:
        limit: 0.1                 # CHOSEN (m): 80 % of the CHOSEN 0.125 m end stop
        action: fault              # CHOSEN: a command past the stroke is a broken test, not something to clip
      velocity:
        limit: 0.3                 # CHOSEN (m/s): a command this fast means a broken test; the valve's own
        action: clamp              # 90 mm/s flow limit (actuator limits.velocity, INFERRED) saturates the motion
      acceleration:
        limit: 200.0               # CHOSEN (m/s^2): ~20 g, far above the earthquake and noise content of x_c
        action: clamp              # CHOSEN
      force:
        limit: 5000.0              # CHOSEN (N): above the RD-1005-3's ~2.2 kN at 1 A, below the load cell's 1.0e+4 N
        action: fault              # CHOSEN
      safe:
        mode: zero                 # CHOSEN: on a fault return to zero ("reference abort"); hold: stay put
        rate: 0.01                 # CHOSEN (m/s): 10 mm/s, a 0.1 m stroke end returns in 10 s

numerical_substructure:
  ros__parameters:
    # BENCH building case 1: m = 1000 kg per floor, 5 % modal damping, K from the benchmark (modes 3.61 /
    # 16.00 / 38.09 Hz). The numerical part is the reference structure less the specimen on floor 1:
    # M - M_E, K - K_E, C - C_E, with M_E = 29.1 kg, K_E = 1.19e+6 N/m, C_E = 114.6 N s/m (BENCH).
    mass: [970.9, 1000.0, 1000.0]                 # kg: 1000 - 29.1 on floor 1
    stiffness:
      form: matrix
      matrix: [2.486550e+7, -2.313400e+7, 5.937000e+6, -2.313400e+7, 3.256100e+7, -1.442000e+7, 5.937000e+6, -1.442000e+7, 9.267000e+6]
    damping:
      form: matrix                                # C of the reference (5 % in every mode of M, K) less C_E at (1, 1)
      matrix: [13969.731916, -7873.223588, 440.391677, -7873.223588, 14943.674235, -6348.933036, 440.391677, -6348.933036, 7222.679868]
    damper:
      direction: [1.0, 0.0, 0.0]                  # the specimen between the ground and floor 1 (BENCH)
    influence: [1.0299721907508497, 1.0, 1.0]     # BENCH: the ground load is -M iota a_g with the full mass M
    integrator: cr                                # CHOSEN: the benchmark integrates in Simulink
    record: elcentro                              # bundled PEER AT2 (El Centro 1940, section 5)
    record_units: auto                            # AT2 header: g
    resampling: linear                            # CHOSEN, as the RTHS benchmark does
    scale: 0.4                                    # 0.4 x El Centro (BENCH)
    duration: 0.0                                 # s; 0.0 = the whole record (40 s)
    pad: 0.0                                      # s of free vibration after the record (CHOSEN)

# riac_controller: RIAC designed for the benchmark's plant (riac design --params benchmark); the /** section gives
# sample_rate (4096.0, BENCH).
riac_controller:
  ros__parameters:
    plant:
      # The controller's model G(s): the benchmark's nominal transfer system (BENCH: the actuator's
      # plant.form transfer_system with its nominal transfer_system.* keys, expanded here).
      numerator: [731958762886.5979]
      denominator: [1.0, 432.23814432989684, 289343.50274914084, 80022361.73539518, 18684082233.676975, 745453608247.4226]
    loop_shape:
      # CHOSEN: setup A's W, which fits this plant too (riac design --params benchmark: crossover 29 Hz, phase
      # margin 64 deg, gain margin 7 dB, stable on the exact plant since the model is the exact plant). The
      # notes that follow are setup A's. NUMBERS.md's reconstruction of Eq. 34, 1.5e+17 / (s^6 + 12500 s^5 + 9.8e+6 s^4
      # + 8.9e+9 s^3 + 3.0e+12 s^2 + 6.0e+14 s + 4.5e+15), has a finite DC gain (33): its loop tracks with a
      # 6.9 % error below 5 Hz (riac design), outside the 1 % asked. This W keeps the paper's intent, a flat
      # tracking band that contains 50 Hz (closed loop -3 dB at ~93 Hz discrete), with an integrator for zero
      # static error, crossover near 29 Hz and a roll-off of relative degree 6 (>= the plant's 4, so W/G is
      # proper): |T| within 0.05 % of 1 below 5 Hz, gamma_min 2.47, phase margin 60 deg (riac design --json).
      numerator: [1.1576e+18]
      denominator: [1.0, 13361.0, 2.0784e+7, 1.9872e+10, 9.5796e+12, 2.6319e+15, 0.0]
    hinf:
      gamma_factor: 1.1            # CHOSEN: gamma = 1.1 gamma_min, the usual margin above the optimum (Eq. 19)
    lqe:
      enabled: true                # SEED: RIAC filters the LVDT with the Kalman estimate (Eq. 21-28)
      process_noise: 2.7e-11       # CHOSEN (m^2, referred to the command): Q/R = 0.1; at 2.7e-10 the LVDT noise
                                   # in x_c clamps the acceleration interlock (4807 of 32768 steps in 8 s)
      measurement_noise: 2.56e-10  # BENCH: the LVDT noise variance of the actuator section, (1.6e-5 m)^2
      time_varying: false          # CHOSEN: the steady-state gain (DARE); true runs Eq. 24-27 from P = 0
    feedforward:
      enabled: true                # SEED: RIAC's third block (Eq. 29-30)
      # Residual delay Td of the H-infinity loop (alpha = Td fs): the design predicts 5.67 ms at 5 Hz on this plant
      # (riac design --params benchmark: suggested_feedforward_delay_ms); with 5.7 ms `riac tune --params benchmark`
      # (BLWN 0.1 mm to 20 Hz, read below 5 Hz) measures a residual delay within 0.01 ms of 0 on the simulated rig.
      delay: 5.7e-3                # MEASURED: `riac tune --params benchmark` reads 5.42 ms below 5 Hz and proposes
                                   # Td + 1/fs = 5.67 ms (2-core VM, Python 3.11.7); 5.7 ms is within 0.05 ms of it
    antiwindup:
      # CHOSEN (riac_ros/control/anti_windup.py): limits x_c's rate inside the controller and conditions its states on it.
      # Passive off (paper section 5) the valve's 0.09 m/s flow limit saturates; without this the loop winds up and the
      # stroke interlock trips (benchmark records elcentro 0.5, kobe 0.3, morgan_hill 1.0). 0.15 m/s: J1 0.32 / 0.34 /
      # 0.50, no fault; 0.09 (the valve's) clips commands the valve can follow (the piston moves slower than x_c).
      # 0.0 = off.
      rate_limit: 0.15
      tracking_time: 0.005         # CHOSEN (s): ~1 / (2 pi f_c), crossover f_c = 29 Hz; 0.02 s and above limit-cycle
    compensator: riac              # riac | hinf | hinf_lqe | inverse_compensation | polynomial_extrapolation | none

# actuator: the benchmark's transfer system with its specimen (actuator_sim/transfer_system.py gives the
# formula), fifth order, resonance 67.2 Hz at zeta 0.019. The interaction is inside G: csi.enabled false.
actuator:
  ros__parameters:
    plant:
      form: transfer_system        # G from the transfer_system keys below
    # The transfer system's nominal values and uncertainty (BENCH: a3, b1, b2, k_e normal), which the Monte
    # Carlo draws from (actuator_sim.transfer_system.draw_plant).
    transfer_system:
      a1_b0: 2.13e+13
      a2: 4.23e+6
      a3: 3.3
      b1: 425.0
      b2: 1.0e+5
      m_e: 29.1
      c_e: 114.6
      k_e: 1.19e+6
      a3_std: 1.3
      b1_std: 3.3
      b2_std: 3.3e+3
      k_e_std: 5.0e+4
    csi:
      enabled: false               # BENCH: G holds the control-structure interaction
      valve_time_constant: 0.0     # unused with csi.enabled false
    substeps: 1                    # CHOSEN
    transport_delay_steps: 0       # CHOSEN: the benchmark's plant has no pure delay
    limits:
      stroke: 0.1                  # CHOSEN (m): the benchmark limits the command in volts (+/- 3.8 V), not the stroke
      velocity: 1.0                # CHOSEN (m/s): the linear benchmark has no flow limit
      force: 8900.0                # BENCH (N): the specimen's force limit
    lvdt:
      bits: 18                     # BENCH: 18-bit A/D
      range: 0.1                   # CHOSEN (m)
    noise:
      white_std: 1.6e-5            # BENCH: noise power 6.25e-14 m^2 s at 4096 Hz, sqrt(6.25e-14 * 4096) m RMS
      line_frequencies: []
      line_amplitudes: []
      psd_file: ''

# The specimen: the benchmark's linear one (BENCH m_e, c_e, k_e); its load cell.
mr_damper:
  ros__parameters:
    specimen: linear
    linear:
      mass: 29.1                   # BENCH (kg)
      damping: 114.6               # BENCH (N s/m)
      stiffness: 1.19e+6           # BENCH (N/m)
    load_cell:
      gain: 1.0
      offset: 0.0
      tare: true
      noise_std: 2.18              # BENCH: noise power 1.16e-3 N^2 s at 4096 Hz, sqrt(1.16e-3 * 4096) N RMS
      bits: 18                     # BENCH: 18-bit A/D
      range: 8900.0                # BENCH (N): the force limit

# identification (riac identify) of the benchmark's transfer system. CHOSEN unless marked.
identification:
  ros__parameters:
    amplitude: 1.0e-3              # CHOSEN (m RMS): the probe keeps the test within limit_fraction of the limits
                                   # (velocity 48 % of the 1 m/s CHOSEN limit here, so it runs at 1 mm)
    bandwidth: 100.0               # CHOSEN (Hz): above the transfer system's lightly damped ~67 Hz mode, so the
                                   # fit follows it (to 50 Hz a fit loses it: |G| 1.45 against 0.067 there)
    duration: 64.0                 # CHOSEN (s)
    settle_time: 2.0               # CHOSEN (s)
    segment_length: 16384          # CHOSEN: 0.25 Hz resolution at 4096 Hz, 31 Welch averages
    damper: false                  # BENCH: G holds the specimen's interaction (actuator csi.enabled false)
    noise_duration: 16.0           # CHOSEN (s)
    limit_fraction: 0.5            # CHOSEN: the predicted peaks stay within half of each actuator limit
    fit:
      numerator_order: 0           # BENCH: the transfer system has no finite zero
      denominator_order: 5         # BENCH: 2nd-order servo-valve, actuator and specimen: 5th order
      iterations: 30               # CHOSEN
      min_coherence: 0.5           # CHOSEN
    # Measured by `riac identify --params benchmark` (2-core VM, Python 3.11.7): the fit is within
    # 0.025 % and 0.01 deg of the transfer system to 30 Hz; no residual peak; no limit acts.

# tuning (riac tune) on the benchmark's plant: the paper's design stage 3 (Fig. 8). CHOSEN unless marked.
tuning:
  ros__parameters:
    amplitude: 1.0e-4              # CHOSEN (m RMS): to 20 Hz no interlock or limit acts (saturated steps 0)
    bandwidth: 20.0                # CHOSEN (Hz): beyond the RTHS band, as for the paper's setups (NUMBERS.md)
    delay_band: 5.0                # CHOSEN (Hz): the RTHS band (0.4 x El Centro on the benchmark's frame); the
                                   # feed-forward cancels a constant delay, the loop's grows with frequency
    duration: 16.0                 # CHOSEN (s)
    settle_time: 2.0               # CHOSEN (s)
    segment_length: 1024           # CHOSEN: 4 Hz FRF resolution at 4096 Hz, 127 Welch averages
    damper: true                   # CHOSEN: with the linear specimen, as the RTHS runs (G holds its interaction)
    estimator: cross_correlation   # CHOSEN: cross_correlation | fei (riac_ros/studies/tuning.py says why)

bridge:
  ros__parameters:
    bridge:
      target_host: 127.0.0.1       # CHOSEN: riac-reference-target on this host; put the dSpace target's address here
      target_port: 25000           # CHOSEN
      bind_host: 127.0.0.1         # CHOSEN: the host's interface towards the target
      bind_port: 0                 # CHOSEN: any free port (the target answers to the sender)
      link_timeout: 0.5            # CHOSEN (s): this host stalls 50-150 ms at times; on a real-time host use a few periods
      force_source: target         # CHOSEN: the rig's load cell comes through the bridge (no mr_damper node runs)

recorder:
  ros__parameters:
    bag:
      path: riac_bag                              # a new directory; riac run sets it to OUT/bag
