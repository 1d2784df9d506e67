# Targets of the equivalent-beam fit: the seed thesis's detailed 3D ANSYS wing (0.75 m half wing).
# Schema: docs/beam_fit.md. Units SI; axes X chordwise aft, Y spanwise root to tip, Z up.
name: thesis_3d_wing
source: "seed thesis Table 4.8 (static), Tables 4.4/4.5 (modes), Appendix A.4 (shapes), A.5 (effective masses), Table 4.20 (inertia)"
static_tip:                    # Table 4.8: tip responses to 1 N m tip moments
  mx_uz_m: 1.881e-2
  my_theta_y_rad: 6.107e-2
  mz_ux_m: -8.487e-5
  sigma_rel: 0.0025
modes:                         # Table 4.4 / Appendix A.5; shapes Appendix A.4
  - {label: 1st flap, type: flap, frequency_hz: 4.23917, shape: "package:thesis/wing_mode1.csv"}
  - {label: 2nd flap, type: flap, frequency_hz: 21.9840, shape: "package:thesis/wing_mode2.csv"}
  - {label: 1st torsion, type: torsion, frequency_hz: 35.8397, shape: "package:thesis/wing_mode3.csv"}
  - {label: 3rd flap, type: flap, frequency_hz: 59.5881, shape: "package:thesis/wing_mode4.csv"}
  - {label: 1st lag, type: lag, frequency_hz: 63.1429, shape: "package:thesis/wing_mode5.csv"}
frequency_sigma_rel: 0.005
mode_shape_method: thesis      # MAC of thesis eqs 4.27-4.28 (shapes scaled by effective-mass ratios)
mode_shape_sigma: 0.05         # in sqrt(1 - MAC): MAC 0.9975 is one sigma
plain_shape_sigma: 0.3        # plain stacked MAC, weakly: fixes the sign of the mass-axis offset
mass:                          # Appendix A.5 mass, Table 4.20 inertia about the centre of mass
  mass_kg: 0.58870
  ixx_kg_m2: 0.0294830
  iyy_kg_m2: 0.0010613
  izz_kg_m2: 0.0305030
  mass_sigma_rel: 0.001
  inertia_sigma_rel: 0.01
effective_mass:                # Appendix A.5, EFFECTIVE MASS column, modes 1..5
  x:    [0.733106e-09, 0.113093e-06, 0.689374e-04, 0.742194e-04, 0.360492]
  y:    [0.336424e-06, 0.227886e-05, 0.603431e-08, 0.375904e-06, 0.451954e-04]
  z:    [0.362771, 0.883415e-01, 0.401289e-04, 0.313460e-01, 0.662125e-05]
  rotx: [0.109955, 0.211362e-02, 0.826215e-05, 0.408924e-03, 0.858314e-07]
  roty: [0.251933e-02, 0.519103e-03, 0.776639e-03, 0.199707e-03, 0.239298e-06]
  rotz: [0.116272e-07, 0.434543e-08, 0.211827e-04, 0.220058e-04, 0.110873]
  # ROTY is taken by ANSYS about the wing's reference axis, which lies some 8 cm from the wing's
  # mass (mode 1's ROTY/Z ratio); a beam on its elastic axis cannot and should not reproduce it,
  # so ROTY (and the tiny Y) only scale the thesis MAC and are not fitted.
  fit_directions: [x, z, rotx, rotz]
  sigma: 0.01
