# Setup A: HIT, large slow actuator (MTS FlexTest inner loop, dSpace), RD-1005-3 MR damper.
# Paper: Ou, Ozdagli, Dyke and Wu (2015), EESD 44:441-460. Values are marked SEED (read from the
# paper), INFERRED (reconstructed, with confidence) or CHOSEN (a stand-in); see NUMBERS.md of the
# project's seed. Put your lab's identified values in a copy of this file and pass it with --params.
/**:
  ros__parameters:
    sample_rate: 1024.0                           # Hz (INFERRED, high: "124 Hz" in the extracted text )
    seed: 1                                       # random seed of every noise source (runs repeat exactly)
    timing:
      mode: lockstep                              # lockstep (deterministic) or realtime (wall clock)
      late_fault_steps: 256                       # CHOSEN: realtime, 0.25 s of late force, or of any silent input, is a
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

/**/numerical_substructure:
  ros__parameters:
    # The frame of paper Eq. 39 survives only as a skeleton (NUMBERS.md: not recoverable), so this is
    # the CHOSEN shear-building stand-in of NUMBERS.md; it has modes at 2.890 / 8.690 / 13.78 Hz.
    # Put identified matrices in with stiffness.form: matrix and damping.form: matrix.
    mass: [419.0, 364.0, 319.0]                   # kg, floors 1-3: the surviving diagonal of Eq. 39 (SEED)
    stiffness:
      form: shear                                 # shear: storey stiffnesses; matrix: full n*n row-major
      storeys: [490000.0, 732000.0, 1000000.0]    # N/m, storey 1 (ground-floor 1) first (CHOSEN, NUMBERS.md)
    damping:
      form: modal                                 # modal, rayleigh or matrix
      ratios: [0.002]                             # 0.2 % in every mode (CHOSEN: "lightly damped", NUMBERS.md)
    damper:
      direction: [1.0, 0.0, 0.0]                  # MR damper between the ground and floor 1 (SEED)
    influence: [1.0, 1.0, 1.0]                    # horizontal ground motion on every floor
    check:
      frequencies: [2.89, 8.69]                   # Hz, the paper's modes 1-2 (SEED; mode 3 unreadable)
      tolerance: 0.005                            # relative (CHOSEN)
    integrator: cr                                # CHOSEN: the paper does not name its integrator
    record: elcentro                              # bundled PEER AT2 (El Centro 1940, section 5)
    record_units: auto                            # AT2 header: g
    resampling: linear                            # CHOSEN, as the RTHS benchmark does
    scale: 0.5                                    # 0.5 x El Centro (INFERRED, high; NUMBERS.md)
    # duration: the whole record by default (0.0); -p duration:=S runs S s of it (not set here, so as
    # not to shadow -p)
    pad: 0.0                                      # s of free vibration after the record (CHOSEN)

# riac_controller, setup A. Status per NUMBERS.md. The shared /** section gives sample_rate (1024.0, INFERRED).
/**/riac_controller:
  ros__parameters:
    plant:
      # The controller's model G(s) of the actuator, paper Eq. 33 (281.79 SEED; the rest INFERRED, low-medium).
      # `riac identify` writes these two keys from the rig (or the simulator) for you.
      numerator: [1.0e+9]
      denominator: [1.0, 281.79, 6.0e+5, 6.0e+7, 1.0e+9]
    loop_shape:
      # REDESIGNED (CHOSEN). NUMBERS.md's reconstruction of Eq. 34, 1.5e+17 / (s^6 + 12500 s^5 + 9.8e+6 s^4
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
      process_noise: 2.7e-10       # CHOSEN (m^2, referred to the command): trades estimate lag against noise
      measurement_noise: 9.0e-12   # CHOSEN (m^2): the LVDT noise variance of the actuator section (white and lines)
      time_varying: false          # CHOSEN: the steady-state gain (DARE); true runs Eq. 24-27 from P = 0
    feedforward:
      enabled: true                # SEED: RIAC's third block (Eq. 29-30)
      # Residual delay Td of the H-infinity loop (alpha = Td fs). NUMBERS.md has 1.5 ms (INFERRED, medium) for
      # the paper's loop; for the redesigned W above the design predicts 5.7 ms at 5 Hz (riac design:
      # suggested_feedforward_delay_ms) and `riac tune` measures it on the rig and prints the value to put here.
      delay: 5.7e-3
    antiwindup:
      # CHOSEN (riac_ros/control/anti_windup.py): limits x_c's rate inside the controller and conditions its states on it.
      # Passive off (paper section 5) the valve's 0.09 m/s flow limit saturates; without this the loop winds up and the
      # stroke interlock trips (benchmark records elcentro 0.5, kobe 0.3, morgan_hill 1.0). 0.15 m/s: J1 0.32 / 0.34 /
      # 0.50, no fault; 0.09 (the valve's) clips commands the valve can follow (the piston moves slower than x_c).
      # 0.0 = off.
      rate_limit: 0.15
      tracking_time: 0.005         # CHOSEN (s): ~1 / (2 pi f_c), crossover f_c = 29 Hz; 0.02 s and above limit-cycle
    # The comparison compensators, each tuned by its own procedure (riac tune --params setup_a --compensator NAME,
    # riac_ros/studies/compensator_tuning.py): the bare actuator (x_c = x_d, damper on) lags 48.56 ms below 5 Hz
    # with amplitude ratio 0.716 (BLWN 0.1 mm RMS to 20 Hz). Not feedforward.delay, the H-infinity loop's residual.
    inverse_compensation:
      delay: 0.049534              # MEASURED: Td + 1/fs (Chen and Ricles 2009)
    polynomial_extrapolation:
      delay: 0.0485578             # MEASURED: Td (Horiuchi et al. 1999)
      order: 3                     # SEED (Horiuchi et al.): a cubic through the last four samples
    ats:
      delay: 0.0485578             # MEASURED: the start of a1 / a0 (Chae et al. 2013)
      amplitude: 0.715777          # MEASURED: the start of 1 / a0
      window: 2.0                  # CHOSEN (s): time constant of the least-squares window
      filter_frequency: 20.0       # CHOSEN (Hz): low-pass of x_c and x_m before the fit
      excitation: 1.0e-5           # CHOSEN (m): below this RMS the coefficients stay near their start
    model_based:
      filter_frequency: 150.0      # CHOSEN (Hz): the inverse of plant.* made proper (60 Hz: J1 0.70, 150 Hz: 0.30 on the BLWN)
      feedback_gain: 0.0           # MEASURED: the smallest J1 of 0, 0.25, 0.5, 1, 2 (Carrion and Spencer 2007)
    compensator: riac              # riac | hinf | hinf_lqe | inverse_compensation | polynomial_extrapolation | ats | model_based | none

# actuator, setup A (HIT: large, slow actuator, MTS FlexTest inner loop, dSpace). Status per NUMBERS.md.
# The shared /** section gives sample_rate (1024.0, INFERRED) and seed.
/**/actuator:
  ros__parameters:
    plant:
      form: coefficients
      # The simulator's true plant, paper Eq. 33: 1.0e+9 / (s^4 + 281.79 s^3 + 6.0e+5 s^2 + 6.0e+7 s + 1.0e+9).
      # 281.79 SEED; the rest INFERRED (low-medium).
      numerator: [1.0e+9]
      denominator: [1.0, 281.79, 6.0e+5, 6.0e+7, 1.0e+9]
    csi:
      # Force path of Eq. 2-9 (specimen force on the piston). INFERRED from a physical reading of Eq. 33
      # (actuator_sim.plant_models.physical_from_coefficients) with CHOSEN piston area 0.0119 m^2
      # (250 kN at 21 MPa), fluid volume 4.0e-3 m^3, bulk modulus 0.7 GPa, leakage pole 5 1/s.
      mass: 170.7                  # INFERRED (kg), from the CHOSEN geometry above
      valve_time_constant: 0.0096929  # INFERRED (s): 1 / the real root (103.17 1/s) of Eq. 33's (D(s) - D(0)) / s
      leakage_pole: 5.0            # CHOSEN (1/s): C_l / K_a
    substeps: 1                    # CHOSEN
    transport_delay_steps: 0       # CHOSEN: Eq. 33 was identified on the rig and already holds its latency
    limits:
      stroke: 0.125                # CHOSEN (m)
      velocity: 0.09               # INFERRED medium-high: 90 mm/s, passive-off runs saturate it (paper section 5)
      force: 2.5e+5                 # CHOSEN (N): the paper's capacity "2? kN" lost its digits
    lvdt:
      bits: 16                     # SEED
      range: 0.125                 # CHOSEN (m): the stroke
    noise:
      white_std: 3.0e-6            # CHOSEN (m)
      line_frequencies: [50.0, 120.0]    # 50 Hz SEED (mains in China); 120 Hz INFERRED (the second peak)
      line_amplitudes: [5.0e-6, 2.0e-6]  # CHOSEN (m)
      psd_file: ''                 # CHOSEN: none (a two-column Hz, m^2/Hz file adds noise shaped to it)

# mr_damper, setup A: the specimen is a LORD RD-1005-3 (0 A / 1.0 A, about 2.2 kN at 1 A).
# CHOSEN stand-in (NUMBERS.md): the modified Bouc-Wen model of Spencer, Dyke, Sain and Carlson (1997) with its
# published parameters, in the published units (N, cm, s; converted to SI inside), recalled from the literature:
# recheck before quoting. Voltage 0-2.25 V stands for the current command.
/**/mr_damper:
  ros__parameters:
    voltage: 2.25                  # passive on (1.0 A), the run default; passive off (0 A) is 0.0 (riac run --damper off)
    substeps: 1                    # CHOSEN: converged (tests/test_mr_damper.py: < 0.05 % RMS error at 1024 Hz)
    bouc_wen:
      c0a: 21.0                    # N s/cm
      c0b: 3.5                     # N s/(cm V)
      k0: 46.9                     # N/cm
      c1a: 283.0                   # N s/cm
      c1b: 2.95                    # N s/(cm V)
      k1: 5.0                      # N/cm
      x0: 14.3                     # cm
      alpha_a: 140.0               # N/cm
      alpha_b: 695.0               # N/(cm V)
      gamma: 363.0                 # cm^-2
      beta: 363.0                  # cm^-2
      A: 301.0
      eta: 190.0                   # 1/s
    load_cell:
      gain: 1.0                    # CHOSEN
      offset: 0.0                  # CHOSEN (N)
      tare: true                   # CHOSEN: zeroed with the damper mounted, at rest (removes -k1 x0 = -71.5 N)
      noise_std: 2.0                # CHOSEN (N)
      bits: 12                     # INFERRED low: dSpace's 12-bit A/D channels
      range: 1.0e+4                 # CHOSEN (N)

# identification (riac identify), setup A. Status per NUMBERS.md.
identification:
  ros__parameters:
    amplitude: 1.0e-3              # CHOSEN (m RMS): Fig. 10 shows a mm-level record; no limit acts
    bandwidth: 50.0                # CHOSEN (Hz): the paper's "1? Hz" lost its digits; 50 Hz covers the 30 Hz
                                   # the fit is judged to (NUMBERS.md's 20 Hz is the tracking test, not this)
    duration: 64.0                 # CHOSEN (s)
    settle_time: 2.0               # CHOSEN (s)
    segment_length: 4096           # CHOSEN: 0.25 Hz resolution, 31 Welch averages
    damper: false                  # SEED: "identified without MR damper attached"
    noise_duration: 16.0           # CHOSEN (s)
    fit:
      numerator_order: 0           # SEED: Eq. 2 / Eq. 33 form
      denominator_order: 4         # SEED: Eq. 2
      iterations: 30               # CHOSEN
      min_coherence: 0.5           # CHOSEN

# tuning (riac tune), setup A: the paper's design stage 3 (Fig. 8). Status per NUMBERS.md.
tuning:
  ros__parameters:
    amplitude: 1.0e-4              # CHOSEN (m RMS): to 20 Hz the command stays under the 0.3 m/s velocity
                                   # interlock (0.2 mm clamps 104 of 18432 steps; riac tune then exits 1)
    bandwidth: 20.0                # INFERRED (NUMBERS.md): BLWN to 20 Hz in simulation (12 Hz in the lab)
    delay_band: 5.0                # CHOSEN (Hz): the RTHS band (0.5 x El Centro, first mode 2.89 Hz SEED); the
                                   # feed-forward cancels a constant delay, the loop's grows with frequency
    duration: 16.0                 # CHOSEN (s)
    settle_time: 2.0               # CHOSEN (s)
    segment_length: 1024           # CHOSEN: 1 Hz FRF resolution, 31 Welch averages
    damper: true                   # CHOSEN: with the specimen at mr_damper.voltage, as the RTHS runs
    estimator: cross_correlation   # CHOSEN: cross_correlation | fei (riac_ros/studies/tuning.py says why)

/**/bridge:
  ros__parameters:
    bridge:
      target_host: 127.0.0.1       # CHOSEN: riac-reference-target on this host; put the dSpace target's address here
      target_port: 25000           # CHOSEN
      bind_host: 127.0.0.1         # CHOSEN: the host's interface towards the target
      bind_port: 0                 # CHOSEN: any free port (the target answers to the sender)
      link_timeout: 0.5            # CHOSEN (s): this host stalls 50-150 ms at times; on a real-time host use a few periods
      force_source: target         # CHOSEN: the rig's load cell comes through the bridge (no mr_damper node runs)

# The recorder (section /**/recorder) keeps its defaults: bag.path riac_bag, which -p bag.path:=DIR sets
# (a value here would shadow -p: rcl applies a node's section after /**, where -p goes); riac run sets it
# to OUT/bag.
