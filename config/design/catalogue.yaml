# Motors and gears for csea-design (the design study of chapter 4).  Every number carries its
# source.  "thesis Table 4.6" = F. Stuhlenmiller, Master thesis, TU Darmstadt 2016, Table 4.6
# (read from the maxon datasheet in its Appendix B.6); "thesis 5.4" = its section 5.4.
# Units: SI except where the key says otherwise.
format_version: 1
motors:
  ec45_flat_70w:
    name: maxon EC 45 flat 70 W, 24 V
    torque_constant_nm_per_a: {value: 0.0369, source: thesis Table 4.6 (k_tau = k_m)}
    terminal_resistance_ohm: {value: 0.608, source: thesis Table 4.6}
    speed_constant_rad_per_s_per_v: {value: 27.12, source: thesis Table 4.6}
    no_load_current_a: {value: 0.234, source: thesis Table 4.6}
    no_load_speed_rad_per_s: {value: 639.84, source: thesis Table 4.6}
    rotor_inertia_kg_m2: {value: 1.81e-5, source: thesis section 4.1 and 5.4 (181 g cm^2)}
    max_efficiency: {value: 0.85, source: thesis section 4.3 (datasheet maximum efficiency)}
    mass_kg: {value: 0.141, source: thesis section 5.4}
    nominal_power_w: {value: 70, source: thesis section 5.4}
  ec60_flat_100w:
    name: maxon EC 60 flat 100 W, 24 V
    # The thesis gives only the power, mass and inertia of this motor (section 5.4, Appendix
    # B.1).  The electrical constants below are NOT verified against the maxon datasheet in
    # this repository (no copy of it here): they are the values of the 24 V winding as we
    # recall the maxon catalogue.  Check them against the current datasheet before relying on
    # the EC 60 flat rows of the report; the report says so next to them.
    torque_constant_nm_per_a: {value: 0.0522, source: 'UNVERIFIED: maxon catalogue, EC 60 flat 100 W 24 V (recalled)'}
    terminal_resistance_ohm: {value: 0.307, source: 'UNVERIFIED: maxon catalogue, EC 60 flat 100 W 24 V (recalled)'}
    speed_constant_rad_per_s_per_v: {value: 19.16, source: 'UNVERIFIED: 183 rpm/V, consistent with 1 / k_tau'}
    no_load_current_a: {value: 0.36, source: 'UNVERIFIED: maxon catalogue, EC 60 flat 100 W 24 V (recalled)'}
    no_load_speed_rad_per_s: {value: 450.3, source: 'UNVERIFIED: 4300 rpm (recalled)'}
    rotor_inertia_kg_m2: {value: 1.21e-4, source: thesis section 5.4 (1210 g cm^2)}
    max_efficiency: {value: 0.85, source: 'UNVERIFIED: assumed equal to the EC 45 flat cap'}
    mass_kg: {value: 0.470, source: thesis section 5.4}
    nominal_power_w: {value: 100, source: thesis section 5.4}
gears:
  shd_20_100:
    name: Harmonic Drive SHD-20-100-2SH
    ratio: {value: 100, source: thesis section 5.4 (proposed gear)}
    efficiency: {value: 0.7, source: thesis Table 4.7 (assumed value)}
  shd_20_160:
    name: Harmonic Drive SHD-20-160-2SH
    ratio: {value: 160, source: thesis section 5.4 (the specimen's gear)}
    efficiency: {value: 0.7, source: thesis Table 4.7 (assumed value)}
