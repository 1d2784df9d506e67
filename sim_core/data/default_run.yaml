# The embedded default test: the thesis wing on the thesis aircraft (chapter 3) at 20 m/s in a
# 1-cosine gust, on the default simulated platform. Schema: docs/run_config.md.
wing: thesis_wing.yaml

aircraft:
  # Table 3.8 without the wing (positions from the nose). The batteries are the adjustable mass.
  components:
    - {name: motor_and_prop,      mass_kg: 0.120, x_m: 0.027}
    - {name: battery_motor,       mass_kg: 0.451, x_m: 0.400, adjustable: true}
    - {name: battery_electronics, mass_kg: 0.063, x_m: 0.400, adjustable: true}
    - {name: servo_wing,          mass_kg: 0.016, x_m: 0.250}
    - {name: servo_tail,          mass_kg: 0.016, x_m: 1.000}
    - {name: microcontroller,     mass_kg: 0.036, x_m: 0.200}
    - {name: esc,                 mass_kg: 0.043, x_m: 0.200}
    - {name: horizontal_tail,     mass_kg: 0.010, x_m: 1.000}
    - {name: vertical_tail,       mass_kg: 0.050, x_m: 1.050}
  wing_x_m: 0.25            # Table 3.8 wing station, taken as the root elastic axis
  wing_table_mass_kg: 2.0   # Table 3.8 (both wings), used only to place the CG
  x_cg_mm: null             # null: Table 3.8 positions as they are (x_CG = 287.75 mm);
                            # 271 (the text's value) moves the batteries to put the CG there
  tail:
    area_m2: 0.05625        # Table 3.7: span 0.5 m x mean chord 0.1125 m (root 0.15, taper 0.5)
    ac_x_m: 1.0378          # table CG (0.28775 m) + tail arm l_h = 0.75 m
    lift_slope_per_rad: 4.18   # Helmbold-Diederich, AR 5, half-chord sweep 13.1 deg
    downwash_gradient: 0.41    # 2 a_w / (pi AR_w) with a_w = 4.83 /rad (AR 7.5)

specimen:
  # The wing in the simulated tunnel as built: it differs from its equivalent beam (the model's
  # wing above) as the thesis's 3D wing differs from its tuned beam, modes within 2 %. The
  # model believes the beam; every figure against free flight is the specimen's.
  bending_stiffness_factor: 1.03
  torsion_stiffness_factor: 0.97
  mass_factor: 1.01

aero:
  density_kg_m3: 1.225
  lift_slope: finite_span   # Helmbold AR 7.5: 4.83 /rad; or two_pi
  aspect_ratio: 7.5
  n_strips: 15

structure:
  n_modes: 5
  damping_ratio: 0.02

flight:
  speed_m_s: 20.0

gust:
  kind: one_minus_cosine
  amplitude_m_s: 0.3
  gradient_m: 1.0
  start_s: 0.2

balance:
  force_noise_std_n: 0.0
  moment_noise_std_nm: 0.0
  cutoff_hz: 0.0
  seed: 1

model:
  inertia_compensation: true
  heave_washout_s: 0.0  # none: exact free-flight heave; runs over ~20 s need one (10 s)

loop:
  period_s: 0.001
  duration_s: 2.0
