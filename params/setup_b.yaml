# Setup B: Purdue IISL, small fast actuator (Shore Western SC6000, Speedgoat), RD-8041-1 MR damper.
# Paper: Ou, Ozdagli, Dyke and Wu (2015), EESD 44:441-460. Values are marked SEED (read from the
# paper), INFERRED (reconstructed, with confidence) or CHOSEN (a stand-in); see NUMBERS.md of the
# project's seed. Put your lab's identified values in a copy of this file and pass it with --params.
/**:
  ros__parameters:
    sample_rate: 1024.0                           # Hz (CHOSEN: not stated for setup B )
    seed: 1                                       # random seed of every noise source (runs repeat exactly)
    timing:
      mode: lockstep                              # lockstep (deterministic) or realtime (wall clock)
      late_fault_steps: 256                       # CHOSEN: realtime, 0.25 s of late force, or of any silent input, is a
                                                  # fault (the reference target's horizon N_p + N_h); this host stalls
                                                  # 50-150 ms now and then (DESIGN.md); on a real-time host use 16 (N_p)
    # Status per NUMBERS.md: the paper gives no limits for setup B, so every value here is CHOSEN.
    # The interlock keys sit in /** so that the one set of limits reaches both the simulated `actuator` node and the
    # hardware `bridge` node (each schema takes the wildcard keys it knows; other nodes ignore them).
    # Keep the stroke and force interlocks inside the actuator's own limits.* (the velocity interlock may lie above
    # the valve's flow limit: the valve then saturates, and the run reports it) (actuator section: stroke 0.05 m, velocity 0.4 m/s,
    # force 1.5e+4 N, all CHOSEN).
    interlock:
      stroke:
        limit: 0.04                # CHOSEN (m): 80 % of the CHOSEN 0.05 m end stop
        action: fault              # CHOSEN
      velocity:
        limit: 0.3                 # CHOSEN (m/s): below the CHOSEN 0.4 m/s valve limit
        action: clamp              # CHOSEN
      acceleration:
        limit: 500.0               # CHOSEN (m/s^2): 30 Hz BLWN at 5 mm needs ~180 m/s^2
        action: clamp              # CHOSEN
      force:
        limit: 5000.0              # CHOSEN (N): above the RD-8041-1's ~2 kN at 1 A, below the load cell's 1.0e+4 N
        action: fault              # CHOSEN
      safe:
        mode: zero                 # CHOSEN
        rate: 0.01                 # CHOSEN (m/s)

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

# riac_controller, setup B. Status per NUMBERS.md. The shared /** section gives sample_rate (1024.0, CHOSEN).
/**/riac_controller:
  ros__parameters:
    plant:
      # The design plant, paper Eq. 37: the average of the damper-off (Eq. 35) and damper-on (Eq. 36) plants.
      # 3.2e+5 SEED; the rest INFERRED (medium).
      numerator: [3.5e+9]
      denominator: [1.0, 507.81, 3.2e+5, 6.05e+7, 3.5e+9]
    loop_shape:
      # Paper intent (SEED): Eq. 38, an integrator with a second-order roll-off, 1.0e+8 / (s^3 + 250 s^2 + 1.8e+5 s)
      # (1.8e+5 SEED, the rest INFERRED, medium). Its relative degree 3 is one short of the plant's 4 (W/G improper),
      # and with it the loop is unstable on the bare damper-off plant Eq. 35 (largest discrete pole 1.077 hinf,
      # 1.0085 riac): Eq. 35's poles at 96 Hz are lightly damped (zeta 0.022), |G35/G37| = 6.4 near 100 Hz, and the
      # shaped-plant nu-gap to Eq. 35 is 0.77 against the margin 1/gamma = 0.35 (Vinnicombe).
      # CHOSEN (design study): the roll-off moves to 22 Hz, zeta 0.6 (w^2 = 1.91e+4, 2 zeta w = 166), the integrator
      # gain to 350 rad/s (Eq. 38: 556), times 1.0e+4 / (s + 1.0e+4) so that W/G is proper:
      # 6.685e+10 / (s^4 + 10166 s^3 + 1.6791e+6 s^2 + 1.91e+8 s). Nu-gap to Eq. 35 0.36 and to Eq. 36 0.18 against
      # 1/gamma = 0.327: the discrete loop is stable on Eq. 35, 36 and 37 for hinf, hinf_lqe and riac (largest
      # poles 0.992 / 0.986, 0.955 / 0.947, 0.925) and tracks every RTHS record with J1 0.013-0.018. Roll-offs
      # below 20 Hz (which the nu-gap bound guarantees on Eq. 35) tracked the damper-on RTHS with J1 0.32-0.39.
      numerator: [6.685e+10]
      denominator: [1.0, 10166.0, 1.6791e+6, 1.91e+8, 0.0]
    hinf:
      gamma_factor: 1.1            # CHOSEN (Eq. 19)
    lqe:
      enabled: true                # SEED
      process_noise: 3.0e-12       # CHOSEN (m^2, referred to the command)
      measurement_noise: 1.0e-12   # CHOSEN (m^2): the actuator section's white LVDT noise (no line peaks in B)
      time_varying: false          # CHOSEN
    feedforward:
      enabled: true                # SEED
      # NUMBERS.md gives Td = 4 ms (SEED/INFERRED, medium-high) for the paper's loop. This loop is slower:
      # `riac tune --params setup_b` (damper on) measured 6.42 ms below 5 Hz, so delay = Td + 1/fs = 7.401 ms.
      delay: 7.401e-3
    antiwindup:
      # CHOSEN: off. No setup B run saturates the valve (0 saturated steps on every record; RIAC's command rate
      # peaks at 0.083 m/s), so the limit would change no command. 0.0 = off.
      rate_limit: 0.0
      tracking_time: 0.0047        # INFERRED (s): ~1 / (2 pi f_c), crossover f_c = 33.8 Hz (riac design)
    # The comparison compensators, each tuned by its own procedure (riac tune --params setup_b --compensator NAME,
    # riac_ros/studies/compensator_tuning.py): the bare actuator (x_c = x_d, damper on) lags 15.80 ms below 5 Hz
    # with amplitude ratio 0.995 (BLWN 0.2 mm RMS to 20 Hz). Not feedforward.delay, the H-infinity loop's residual.
    inverse_compensation:
      delay: 0.016772              # MEASURED: Td + 1/fs (Chen and Ricles 2009); BLWN J1 1.027 bare -> 0.699
    polynomial_extrapolation:
      delay: 0.0157959             # MEASURED: Td (Horiuchi et al. 1999); BLWN J1 1.027 bare -> 0.223
      order: 3                     # SEED (Horiuchi et al.): a cubic through the last four samples
    ats:
      delay: 0.0157959             # MEASURED (the bare delay above): the start of a1 / a0 (Chae et al. 2013)
      amplitude: 0.9949            # MEASURED (the bare amplitude above): the start of 1 / a0
      window: 2.0                  # CHOSEN (s): time constant of the least-squares window
      filter_frequency: 20.0       # CHOSEN (Hz): low-pass of x_c and x_m before the fit
      excitation: 1.0e-5           # CHOSEN (m): below this RMS the coefficients stay near their start
    model_based:
      filter_frequency: 150.0      # CHOSEN (Hz), as setup A: the inverse of plant.* made proper
      feedback_gain: 2.0           # MEASURED: the smallest J1 of 0, 0.25, 0.5, 1, 2 (BLWN J1 0.534 -> 0.422), the grid's top
    compensator: riac              # riac | hinf | hinf_lqe | inverse_compensation | polynomial_extrapolation | ats | model_based | none

# actuator, setup B (Purdue IISL: small, fast actuator, Shore Western SC6000, Speedgoat). Status per NUMBERS.md.
# The shared /** section gives sample_rate (1024.0, CHOSEN) and seed.
/**/actuator:
  ros__parameters:
    plant:
      form: coefficients
      # The simulator's true plant is the damper-off plant, paper Eq. 35:
      # 3.5e+9 / (s^4 + 175.47 s^3 + 3.8e+5 s^2 + 5.5e+7 s + 3.5e+9). 3.8e+5 SEED; the rest INFERRED (medium).
      # With the damper attached the force path below changes it (control-structure interaction): identified at
      # 2.25 V it moves toward Eq. 36's SEED coefficients (s^3 ~750 vs 639.5, s ~8.2e+7 vs 7.1e+7) but stays slower
      # than Eq. 36 in 0-30 Hz (a passive load on Eq. 2-9 cannot speed the actuator up); see the CSI notes.
      numerator: [3.5e+9]
      denominator: [1.0, 175.47, 3.8e+5, 5.5e+7, 3.5e+9]
    csi:
      # INFERRED from a physical reading of Eq. 35 with CHOSEN piston area 7.1e-4 m^2 (15 kN at 21 MPa),
      # fluid volume 1.0e-4 m^3, bulk modulus 0.7 GPa, leakage pole 5 1/s.
      mass: 37.6                   # INFERRED (kg), from the CHOSEN geometry above
      valve_time_constant: 0.0068317  # INFERRED (s): 1 / the real root (146.38 1/s) of Eq. 35's (D(s) - D(0)) / s
      leakage_pole: 5.0            # CHOSEN (1/s)
    substeps: 1                    # CHOSEN
    transport_delay_steps: 0       # CHOSEN: Eq. 35 was identified on the rig and already holds its latency
    limits:
      stroke: 0.05                 # CHOSEN (m)
      velocity: 0.4                # CHOSEN (m/s): a small, fast actuator; the paper gives no number
      force: 1.5e+4                 # CHOSEN (N): the paper's capacity "1? kN" lost its digits
    lvdt:
      bits: 18                     # SEED: 18-bit Speedgoat analog I/O
      range: 0.05                  # CHOSEN (m): the stroke
    noise:
      white_std: 1.0e-6            # CHOSEN (m)
      line_frequencies: [60.0]     # SEED: "well grounded", no significant peak: amplitude 0
      line_amplitudes: [0.0]       # SEED (see above)
      psd_file: ''                 # CHOSEN: none

# mr_damper, setup B: the specimen is a LORD RD-8041-1 through a Wonder Box (0 A / 1.0 A, about 2 kN at 5 cm/s and 1 A).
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
      noise_std: 1.0                # CHOSEN (N)
      bits: 18                     # SEED: 18-bit Speedgoat analog I/O
      range: 1.0e+4                 # CHOSEN (N)

# identification (riac identify), setup B. Status per NUMBERS.md.
identification:
  ros__parameters:
    amplitude: 1.0e-3              # CHOSEN (m RMS): no limit acts
    bandwidth: 50.0                # CHOSEN (Hz): the paper's "1? Hz" lost its digits; above the 30 Hz judged
    duration: 64.0                 # CHOSEN (s)
    settle_time: 2.0               # CHOSEN (s)
    segment_length: 4096           # CHOSEN
    damper: false                  # SEED: Eq. 35 is the damper-off identification; set true (with
                                   # mr_damper.voltage 2.25) for the damper-on one of Eq. 36
    noise_duration: 16.0           # CHOSEN (s)
    fit:
      numerator_order: 0           # SEED: Eq. 35-37 form
      denominator_order: 4         # SEED: Eq. 2
      iterations: 30               # CHOSEN
      min_coherence: 0.5           # CHOSEN

# tuning (riac tune), setup B: the paper's design stage 3 (Fig. 8). Status per NUMBERS.md.
tuning:
  ros__parameters:
    amplitude: 2.0e-4              # CHOSEN (m RMS): at 0.5 mm to 30 Hz the command clamps on 404 steps
    bandwidth: 20.0                # INFERRED (NUMBERS.md): 20 Hz as in the lab (30 Hz in simulation clamps the 500 m/s^2
                                   # acceleration interlock on this loop, whose feed-forward alpha is 7.6)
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
      target_host: 127.0.0.1       # CHOSEN: riac-reference-target on this host; put the Speedgoat's address here
      target_port: 25000           # CHOSEN
      bind_host: 127.0.0.1         # CHOSEN
      bind_port: 0                 # CHOSEN: any free port
      link_timeout: 0.5            # CHOSEN (s): this host stalls 50-150 ms at times; on a real-time host use a few periods
      force_source: target         # CHOSEN

# The recorder (section /**/recorder) keeps its defaults: bag.path riac_bag, which -p bag.path:=DIR sets
# (a value here would shadow -p: rcl applies a node's section after /**, where -p goes); riac run sets it
# to OUT/bag.
