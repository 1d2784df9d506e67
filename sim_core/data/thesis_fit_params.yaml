# Parametrisation of the equivalent-beam fit of the thesis wing (schema: docs/beam_fit.md).
name: identified_equivalent_beam
# Segment ends: the thesis's four sections (root chassis 0.05, bays to 0.365 and 0.725, tip),
# with the two long bays split in three, so nine segments in all.
span_breaks_m: [0.05, 0.155, 0.26, 0.365, 0.485, 0.605, 0.725, 0.75]
point_inertias: distribute     # the thesis's lumped I_xx, I_yy become distributed inertias
fit_element_size_m: 0.02
verify_element_size_m: 0.005
smoothness_weight: 3.0
free:
  - {property: ei_flap_nm2, per: segment, lower_factor: 0.1, upper_factor: 10}
  - {property: gj_nm2, per: segment, lower_factor: 0.1, upper_factor: 10}
  - {property: ei_lag_nm2, per: global, lower_factor: 0.2, upper_factor: 5}
  - {property: mass_per_length_kg_m, per: segment, lower_factor: 0.2, upper_factor: 5}
  - {property: torsional_inertia_kg_m, per: segment, lower: 1.0e-6, upper: 1.0e-2}
  - {property: flap_rotary_inertia_kg_m, per: segment, lower: 1.0e-8, upper: 5.0e-2}
  - {property: lag_rotary_inertia_kg_m, per: global, lower: 1.0e-6, upper: 1.0e-2}
  - {property: mass_axis_chord, per: segment, lower: 0.0, upper: 0.7}
