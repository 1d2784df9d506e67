# The thesis's tuned equivalent beam of the 0.75 m half wing (seed thesis, chapter 4).
# Stiffness: Table 4.16 area moments with E and G of Table 4.2 (aluminium 7075-T6).
# Mass: Table 4.18 (area, density). Point inertias: eqs 4.24 (torsion) and 4.26 (flap rotation),
# at the segment mid-spans (section 4.6.3), negligible translational mass.
# The chordwise position of the spar (elastic axis) is not given in the thesis: 0.35 c is assumed
# here; the thesis beam's centre of mass lies on the beam axis (X = 0), so mass axis = elastic axis.
name: thesis_equivalent_beam
source: "seed thesis Tables 4.2, 4.16, 4.18; eqs 4.24, 4.26"
chord_m: 0.2
elastic_axis_chord: 0.35
mass_axis_chord: 0.35
element_size_m: 0.005
material:
  youngs_modulus_pa: 7.1e10
  shear_modulus_pa: 2.6692e10
segments:
  - {length_m: 0.050, i_yy_m4: 3.040e-10, j_m4: 2.254e-09, i_zz_m4: 5.422e-08, area_m2: 1.011e-03, density_kg_m3: 1178.685}
  - {length_m: 0.315, i_yy_m4: 1.999e-10, j_m4: 6.787e-10, i_zz_m4: 4.660e-08, area_m2: 4.463e-04, density_kg_m3: 1493.172}
  - {length_m: 0.360, i_yy_m4: 2.074e-10, j_m4: 3.196e-10, i_zz_m4: 4.391e-08, area_m2: 5.194e-04, density_kg_m3: 1574.492}
  - {length_m: 0.025, i_yy_m4: 6.280e-11, j_m4: 1.441e-09, i_zz_m4: 3.681e-08, area_m2: 6.350e-04, density_kg_m3: 1556.067}
point_inertias:
  - {span_m: 0.025,  ixx_kg_m2: 0.0007, iyy_kg_m2: 0.000203957}
  - {span_m: 0.2075, ixx_kg_m2: 0.0007, iyy_kg_m2: 0.000203957}
  - {span_m: 0.545,  ixx_kg_m2: 0.0007, iyy_kg_m2: 0.000203957}
  - {span_m: 0.7375, ixx_kg_m2: 0.0007, iyy_kg_m2: 0.000203957}
