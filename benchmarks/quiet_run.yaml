# The default run without excitation, on an ideal platform: for soaks and timing on a machine whose
# loop latency exceeds the hybrid loop's stability margin (see README, realtime clock).
wing: thesis_wing.yaml
aircraft:
  components:
  - name: motor_and_prop
    mass_kg: 0.12
    x_m: 0.027
  - name: battery_motor
    mass_kg: 0.451
    x_m: 0.4
    adjustable: true
  - name: battery_electronics
    mass_kg: 0.063
    x_m: 0.4
    adjustable: true
  - name: servo_wing
    mass_kg: 0.016
    x_m: 0.25
  - name: servo_tail
    mass_kg: 0.016
    x_m: 1.0
  - name: microcontroller
    mass_kg: 0.036
    x_m: 0.2
  - name: esc
    mass_kg: 0.043
    x_m: 0.2
  - name: horizontal_tail
    mass_kg: 0.01
    x_m: 1.0
  - name: vertical_tail
    mass_kg: 0.05
    x_m: 1.05
  wing_x_m: 0.25
  wing_table_mass_kg: 2.0
  x_cg_mm: null
  tail:
    area_m2: 0.05625
    ac_x_m: 1.0378
    lift_slope_per_rad: 4.18
    downwash_gradient: 0.41
aero:
  density_kg_m3: 1.225
  lift_slope: finite_span
  aspect_ratio: 7.5
  n_strips: 15
structure:
  n_modes: 5
  damping_ratio: 0.02
flight:
  speed_m_s: 20.0
gust:
  kind: one_minus_cosine
  amplitude_m_s: 0.0
  gradient_m: 1.0
  start_s: 0.2
balance:
  force_noise_std_n: 0.0
  moment_noise_std_nm: 0.0
  cutoff_hz: 0.0
  seed: 1
model:
  inertia_compensation: true
loop:
  period_s: 0.001
  duration_s: 2.0
platform:
  heave_servo: &id001
    model: ideal
    delay_s: 0.0
    position_noise_std: 0.0
    velocity_noise_std: 0.0
    acceleration_noise_std: 0.0
    position_quantum: 0.0
  pitch_servo: *id001
