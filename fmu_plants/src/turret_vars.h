/*
 * Variables of the TurretPlant FMU: the one list both FMI wrappers and the generated
 * modelDescription.xml files are made from (fmu_plants/build.py reads the X(...) list as the
 * C preprocessor expands it).
 *
 * X(ID, "name", causality, variability, start, min, max, "unit", "description")
 *   causality: input | output | parameter;  variability: continuous | fixed
 *   min, max: the declared range, written to both modelDescription files and enforced by
 *   the set functions (a value outside it, or any non-finite value, is an FMI error with a
 *   logged message); NOLIM for outputs, which declare none.
 *   Reals get value references 1.., integers 1001.. in the order listed; 0 is time.
 *   Sign conventions (SI units): hull frame x forward, y left, z up. Pitch positive nose up,
 *   roll positive right side down, yaw and traverse positive counter-clockwise seen from
 *   above, elevation positive muzzle up; positive u gives positive motor torque and positive
 *   relative rate.
 */
#ifndef TURRET_VARS_H
#define TURRET_VARS_H

/* The drive and friction parameters of one axis, the same list for both (X lines as below):
 *   A, a: the suffix of the ids and of the names (EL, "el");  Axis, axis: the axis in the
 *   descriptions ("Elevation", "elevation");  load: what the axis moves ("gun");  then the
 *   start values that differ between the axes: drive torque at |u| = 1, Coulomb friction,
 *   viscous friction, LuGre sigma0 and sigma1, motor inertia. */
#define TURRET_AXIS(X, A, a, Axis, axis, load, torque, coulomb, viscous, sigma0, sigma1, motor_j) \
  X(MAX_TORQUE_##A, "max_torque_" a "_nm", parameter, fixed, torque, 1, 1e7, "N.m", Axis " drive torque at |u| = 1 (saturation)") \
  X(FRICTION_##A, "friction_" a "_nm", parameter, fixed, coulomb, 0, 1e7, "N.m", Axis " Coulomb friction torque") \
  X(STICTION_RATIO_##A, "stiction_ratio_" a, parameter, fixed, 1.0, 1, 10, "1", Axis " breakaway torque / Coulomb torque (>= 1)") \
  X(VISCOUS_##A, "viscous_" a "_nms", parameter, fixed, viscous, 0, 1e7, "N.m.s/rad", Axis " viscous friction") \
  X(STRIBECK_V_##A, "stribeck_velocity_" a "_dps", parameter, fixed, 0.5, 1e-3, 100, "deg/s", Axis " Stribeck velocity (friction_law_" a " 1 and 2)") \
  X(LUGRE_S0_##A, "lugre_sigma0_" a, parameter, fixed, sigma0, 1e3, 1e12, "N.m/rad", Axis " LuGre bristle stiffness sigma0 (friction_law_" a " 2)") \
  X(LUGRE_S1_##A, "lugre_sigma1_" a, parameter, fixed, sigma1, 0, 1e9, "N.m.s/rad", Axis " LuGre bristle damping sigma1 (friction_law_" a " 2)") \
  X(RIPPLE_##A, "friction_ripple_" a, parameter, fixed, 0.0, 0, 1, "1", Axis " friction ripple: amplitude as a fraction of the friction level (0 = off)") \
  X(RIPPLE_PERIOD_##A, "friction_ripple_period_" a "_deg", parameter, fixed, 1.0, 1e-3, 360, "deg", Axis " friction ripple period in " load " angle") \
  X(ASYM_##A, "friction_asymmetry_" a, parameter, fixed, 1.0, 0.1, 10, "1", Axis " friction in the negative direction / positive direction") \
  X(CURRENT_TAU_##A, "current_loop_tau_" a "_s", parameter, fixed, 0.0, 0, 1, "s", "First-order lag of the " axis " drive torque (0 = use current_loop_tau_s)") \
  X(BACKLASH_##A, "backlash_" a "_deg", parameter, fixed, 0.0, 0, 10, "deg", Axis " gear backlash: total dead band between motor and " load " (0 = off)") \
  X(MOTOR_J_##A, "motor_inertia_" a "_kgm2", parameter, fixed, motor_j, 0.1, 1e5, "kg.m2", Axis " motor and gear inertia seen at the " load ", part of j_" a "_kgm2 (used with backlash)")

#define TURRET_REALS(X) \
  X(U_EL, "u_el", input, continuous, 0.0, -10, 10, "1", "Elevation torque command, fraction of max_torque_el_nm, clipped to [-1, 1]") \
  X(U_TR, "u_tr", input, continuous, 0.0, -10, 10, "1", "Traverse torque command, fraction of max_torque_tr_nm, clipped to [-1, 1]") \
  X(SPEED_KMH, "speed_kmh", input, continuous, 10.0, -100, 200, "km/h", "Vehicle speed along the course") \
  X(FRICTION_SCALE_EL, "friction_scale_el", input, continuous, 1.0, 0, 100, "1", "Multiplies the elevation friction levels (Coulomb and static)") \
  X(FRICTION_SCALE_TR, "friction_scale_tr", input, continuous, 1.0, 0, 100, "1", "Multiplies the traverse friction levels (Coulomb and static)") \
  X(INERTIA_SCALE_EL, "inertia_scale_el", input, continuous, 1.0, 0.05, 20, "1", "Multiplies the elevation inertia (the gun side with backlash)") \
  X(INERTIA_SCALE_TR, "inertia_scale_tr", input, continuous, 1.0, 0.05, 20, "1", "Multiplies the traverse inertia (the turret side with backlash)") \
  /* elevation axis */ \
  X(J_EL, "j_el_kgm2", parameter, fixed, 3400.0, 100, 1e6, "kg.m2", "Elevating mass inertia about the trunnions") \
  X(GUN_MASS, "gun_mass_kg", parameter, fixed, 2200.0, 0, 1e5, "kg", "Elevating mass") \
  X(GUN_COG, "gun_cog_m", parameter, fixed, 0.12, -2, 2, "m", "COG of the elevating mass ahead of the trunnions, along the bore") \
  TURRET_AXIS(X, EL, "el", "Elevation", "elevation", "gun", 10000.0, 1000.0, 200.0, 1.0e7, \
              2.0e5, 300.0) \
  X(EL_MIN, "elevation_min_deg", parameter, fixed, -9.0, -90, 90, "deg", "Lower elevation stop (depression limit)") \
  X(EL_MAX, "elevation_max_deg", parameter, fixed, 20.0, -90, 90, "deg", "Upper elevation stop") \
  X(EL_STOP_K, "elevation_stop_stiffness", parameter, fixed, 5.0e7, 0, 1e10, "N.m/rad", "Stiffness of the elevation stops") \
  X(EL_STOP_C, "elevation_stop_damping", parameter, fixed, 2.0e5, 0, 1e7, "N.m.s/rad", "Damping of the elevation stops (only while in contact)") \
  /* traverse axis */ \
  X(J_TR, "j_tr_kgm2", parameter, fixed, 25000.0, 100, 1e6, "kg.m2", "Turret inertia about the traverse axis") \
  TURRET_AXIS(X, TR, "tr", "Traverse", "traverse", "turret", 40000.0, 4000.0, 1000.0, 4.0e7, \
              1.0e6, 2000.0) \
  X(CURRENT_TAU, "current_loop_tau_s", parameter, fixed, 0.0, 0, 1, "s", "First-order lag of both torque drives (0 = ideal)") \
  /* turret geometry */ \
  X(RING_X, "ring_x_m", parameter, fixed, 0.3, -5, 5, "m", "Turret ring centre ahead of the hull COG") \
  X(TRUNNION_OFFSET, "trunnion_offset_m", parameter, fixed, 0.9, -5, 5, "m", "Trunnions ahead of the turret ring centre") \
  X(TRUNNION_HEIGHT, "trunnion_height_m", parameter, fixed, 1.1, -5, 5, "m", "Trunnions above the hull COG") \
  /* hull and suspension */ \
  X(VEHICLE_MASS, "vehicle_mass_kg", parameter, fixed, 40000.0, 5000, 2e5, "kg", "Combat mass (sprung + unsprung)") \
  X(WHEEL_MASS, "wheel_mass_kg", parameter, fixed, 150.0, 10, 2000, "kg", "Unsprung mass per road wheel station (wheel, arm, track share)") \
  X(PITCH_INERTIA, "hull_pitch_inertia_kgm2", parameter, fixed, 1.4e5, 1e3, 1e7, "kg.m2", "Sprung mass pitch inertia about its COG") \
  X(ROLL_INERTIA, "hull_roll_inertia_kgm2", parameter, fixed, 5.2e4, 1e3, 1e7, "kg.m2", "Sprung mass roll inertia about its COG") \
  X(WHEEL_SPACING, "wheel_spacing_m", parameter, fixed, 0.7, 0.1, 2, "m", "Road wheel spacing (7 stations per side, centred on the COG)") \
  X(TRACK_WIDTH, "track_width_m", parameter, fixed, 2.7, 0.5, 5, "m", "Track centre distance") \
  X(SPRING_RATE, "spring_rate_npm", parameter, fixed, 1.38e5, 1e3, 1e7, "N/m", "Torsion bar rate at the wheel, per station") \
  X(DAMPER_RATE, "damper_nspm", parameter, fixed, 1.3e4, 0, 1e5, "N.s/m", "Hydraulic damper rate at the wheel, per damped station") \
  X(WHEEL_TRAVEL, "wheel_travel_m", parameter, fixed, 0.37, 0.01, 2, "m", "Wheel travel from spring free length to the bump stop") \
  X(BUMP_K, "bump_stop_stiffness_npm", parameter, fixed, 2.0e6, 0, 1e8, "N/m", "Bump stop stiffness beyond wheel_travel_m") \
  X(GROUND_K, "ground_stiffness_npm", parameter, fixed, 2.0e6, 1e5, 1e8, "N/m", "Wheel-track-ground contact stiffness per station (one-sided)") \
  X(GROUND_C, "ground_damping_nspm", parameter, fixed, 3.0e3, 0, 1e5, "N.s/m", "Wheel-track-ground contact damping per station (one-sided)") \
  X(CONTACT_LENGTH, "contact_length_m", parameter, fixed, 0.3, 0, 5, "m", "Length over which wheel and track bridge the profile (moving average)") \
  /* terrain and path */ \
  X(TERRAIN_START, "terrain_start_m", parameter, fixed, 5.0, 0, 1e5, "m", "Flat run-in before the profile starts (5 m ramp-in)") \
  X(APG_HEIGHT, "apg_height_m", parameter, fixed, 0.1, 0, 1, "m", "APG-style course: half-sine bump height") \
  X(APG_LENGTH, "apg_length_m", parameter, fixed, 1.0, 0.05, 20, "m", "APG-style course: bump length") \
  X(APG_SPACING, "apg_spacing_m", parameter, fixed, 5.0, 0.1, 100, "m", "APG-style course: bump spacing (period)") \
  X(APG_JITTER, "apg_spacing_jitter", parameter, fixed, 0.0, 0, 0.9, "1", "APG-style course: bump gaps drawn from spacing*(1 +- jitter) with the seed (0 = periodic)") \
  X(APG_LR_OFFSET, "apg_lr_offset_m", parameter, fixed, 0.0, -100, 100, "m", "APG-style course: right-track bumps shifted back by this distance") \
  X(SINUS_AMPLITUDE, "sinus_amplitude_m", parameter, fixed, 0.05, 0, 1, "m", "Sinusoidal track: amplitude") \
  X(SINUS_WAVELENGTH, "sinus_wavelength_m", parameter, fixed, 10.0, 0.5, 1000, "m", "Sinusoidal track: wavelength") \
  X(SINUS_PHASE_LR, "sinus_phase_lr_deg", parameter, fixed, 90.0, -360, 360, "deg", "Sinusoidal track: phase of the right track behind the left") \
  X(PATH_HEADING_AMP, "path_heading_amp_deg", parameter, fixed, 10.0, 0, 90, "deg", "Slalom path: heading amplitude") \
  X(PATH_WAVELENGTH, "path_wavelength_m", parameter, fixed, 40.0, 1, 1e4, "m", "Slalom path: wavelength along the distance travelled") \
  /* sensors */ \
  X(GYRO_NOISE_SIGMA, "gyro_noise_sigma_dps", parameter, fixed, 0.0, 0, 100, "deg/s", "Gyro noise standard deviation (0 = off; thesis 6.1: 0.14)") \
  X(GYRO_NOISE_MAX, "gyro_noise_max_dps", parameter, fixed, 0.95, 0, 1000, "deg/s", "Gyro noise bound (thesis 6.1: 0.95)") \
  X(GYRO_QUANT, "gyro_quantum_dps", parameter, fixed, 0.0, 0, 10, "deg/s", "Gyro output quantum (0 = off)") \
  /* initial state and integration */ \
  X(INIT_BOUNCE, "initial_bounce_m", parameter, fixed, 0.0, -0.5, 0.5, "m", "Initial hull height above static equilibrium (drop test)") \
  X(INIT_PITCH, "initial_pitch_deg", parameter, fixed, 0.0, -30, 30, "deg", "Initial hull pitch from static equilibrium") \
  X(INIT_ROLL, "initial_roll_deg", parameter, fixed, 0.0, -30, 30, "deg", "Initial hull roll from static equilibrium") \
  X(INIT_ELEVATION, "initial_elevation_deg", parameter, fixed, 0.0, -90, 90, "deg", "Initial gun elevation relative to the hull") \
  X(INIT_TRAVERSE, "initial_traverse_deg", parameter, fixed, 0.0, -360, 360, "deg", "Initial turret angle relative to the hull") \
  X(SUBSTEP, "substep_s", parameter, fixed, 2.5e-4, 1e-6, 2e-3, "s", "Maximum internal integration step") \
  /* outputs */ \
  X(GYRO_EL, "gyro_el", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Elevation feedback gyro: inertial rate about the trunnion axis") \
  X(GYRO_TR, "gyro_tr", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Traverse feedback gyro: inertial rate about the turret vertical axis") \
  X(REL_RATE_EL, "rel_rate_el", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Gun rate relative to the turret") \
  X(REL_RATE_TR, "rel_rate_tr", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Turret rate relative to the hull") \
  X(REL_ANGLE_EL, "rel_angle_el", output, continuous, 0.0, NOLIM, NOLIM, "rad", "Gun elevation relative to the turret") \
  X(REL_ANGLE_TR, "rel_angle_tr", output, continuous, 0.0, NOLIM, NOLIM, "rad", "Turret angle relative to the hull (not wrapped)") \
  X(HULL_RATE_EL, "hull_rate_el", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Hull disturbance gyro about the trunnion axis") \
  X(HULL_RATE_TR, "hull_rate_tr", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Hull disturbance gyro about the traverse axis") \
  X(ACCEL_EL, "accel_el", output, continuous, 0.0, NOLIM, NOLIM, "m/s2", "Specific force at the trunnions perpendicular to the bore (+g at rest)") \
  X(FRICTION_TORQUE_EL, "friction_torque_el", output, continuous, 0.0, NOLIM, NOLIM, "N.m", "Applied elevation friction torque (friction law + viscous)") \
  X(FRICTION_TORQUE_TR, "friction_torque_tr", output, continuous, 0.0, NOLIM, NOLIM, "N.m", "Applied traverse friction torque (friction law + viscous)") \
  X(UNBALANCE_TORQUE_EL, "unbalance_torque_el", output, continuous, 0.0, NOLIM, NOLIM, "N.m", "Unbalance torque, -gun_mass_kg * gun_cog_m * accel_el") \
  X(MOTOR_TORQUE_EL, "motor_torque_el", output, continuous, 0.0, NOLIM, NOLIM, "N.m", "Elevation drive torque") \
  X(MOTOR_TORQUE_TR, "motor_torque_tr", output, continuous, 0.0, NOLIM, NOLIM, "N.m", "Traverse drive torque") \
  X(HULL_BOUNCE, "hull_bounce", output, continuous, 0.0, NOLIM, NOLIM, "m", "Hull COG height above its static equilibrium on flat ground") \
  X(HULL_PITCH, "hull_pitch", output, continuous, 0.0, NOLIM, NOLIM, "rad", "Hull pitch, nose up positive") \
  X(HULL_ROLL, "hull_roll", output, continuous, 0.0, NOLIM, NOLIM, "rad", "Hull roll, right side down positive") \
  X(HULL_BOUNCE_RATE, "hull_bounce_rate", output, continuous, 0.0, NOLIM, NOLIM, "m/s", "Hull vertical velocity") \
  X(HULL_PITCH_RATE, "hull_pitch_rate", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Hull pitch rate") \
  X(HULL_ROLL_RATE, "hull_roll_rate", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Hull roll rate") \
  X(HULL_YAW_RATE, "hull_yaw_rate", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Hull yaw rate (from the path)") \
  X(DISTANCE, "distance", output, continuous, 0.0, NOLIM, NOLIM, "m", "Distance travelled") \
  X(HULL_SAG, "hull_sag", output, continuous, 0.0, NOLIM, NOLIM, "m", "Hull COG below its unloaded position (springs and contacts at free length)") \
  X(HULL_ENERGY, "hull_energy", output, continuous, 0.0, NOLIM, NOLIM, "J", "Mechanical energy of hull and wheels above static equilibrium") \
  X(TERRAIN_LEFT, "terrain_left", output, continuous, 0.0, NOLIM, NOLIM, "m", "Profile height of the left track under the hull COG (unfiltered)") \
  X(TERRAIN_RIGHT, "terrain_right", output, continuous, 0.0, NOLIM, NOLIM, "m", "Profile height of the right track under the hull COG (unfiltered)") \
  X(WHEELS_IN_CONTACT, "wheels_in_contact", output, continuous, 0.0, NOLIM, NOLIM, "1", "Number of road wheels touching the ground") \
  X(MOTOR_ANGLE_EL, "motor_angle_el", output, continuous, 0.0, NOLIM, NOLIM, "rad", "Elevation motor side angle seen at the gun (rel_angle_el + backlash gap)") \
  X(MOTOR_ANGLE_TR, "motor_angle_tr", output, continuous, 0.0, NOLIM, NOLIM, "rad", "Traverse motor side angle seen at the turret (rel_angle_tr + backlash gap)") \
  X(MOTOR_RATE_EL, "motor_rate_el", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Elevation motor side rate seen at the gun, relative to the turret") \
  X(MOTOR_RATE_TR, "motor_rate_tr", output, continuous, 0.0, NOLIM, NOLIM, "rad/s", "Traverse motor side rate seen at the turret, relative to the hull")

#define TURRET_INTS(X) \
  X(TERRAIN, "terrain", parameter, fixed, 0, 0, 3, "", "Terrain: 0 flat, 1 APG-style bumps, 2 sinusoidal track, 3 ISO 8608 random") \
  X(SEED, "seed", parameter, fixed, 0, 0, 2147483647, "", "Seed of the ISO 8608 phases and of the sensor noise") \
  X(ISO_CLASS, "iso_class", parameter, fixed, 4, 1, 8, "", "ISO 8608 road class 1..8 = A..H (geometric-mean PSD)") \
  X(PATH, "path", parameter, fixed, 0, 0, 1, "", "Path: 0 straight, 1 sinusoidal heading (slalom)") \
  X(DAMPER_MASK, "damper_mask", parameter, fixed, 103, 0, 127, "", "Bit i set = damper on station i+1 (front = 1); 103 = stations 1,2,3,6,7") \
  X(DAC_BITS, "dac_bits", parameter, fixed, 0, 0, 30, "", "Quantize u_el/u_tr to this many bits over [-1, 1] (0 = off; thesis 6.1: 12)") \
  X(FRICTION_LAW_EL, "friction_law_el", parameter, fixed, 0, 0, 2, "", "Elevation friction law: 0 Coulomb with sticking, 1 Stribeck, 2 LuGre") \
  X(FRICTION_LAW_TR, "friction_law_tr", parameter, fixed, 0, 0, 2, "", "Traverse friction law: 0 Coulomb with sticking, 1 Stribeck, 2 LuGre")

#define TV_ENUM_R(id, name, caus, var, start, lo, hi, unit, desc) R_##id,
#define TV_ENUM_I(id, name, caus, var, start, lo, hi, unit, desc) I_##id,
enum { TURRET_REALS(TV_ENUM_R) N_REALS };
enum { TURRET_INTS(TV_ENUM_I) N_INTS };

#define VR_TIME 0u
#define VR_REAL0 1u
#define VR_INT0 1001u

#endif
