# `make sweep`: SMC against AFSMC over the +-20 % parameter-uncertainty class the switching gains
# are designed for (shared.design_uncertainty = 0.2), from starts within 5 m of the path's start.
# Every Table 2 parameter but g takes its own factor, uniform in [0.8, 1.2]; the controllers and
# the inverter keep the nominal Table 2 values. Starts: x and y uniform in [-3.5, 3.5] m, z in
# [-0.5, 0.5] m (at most 4.97 m from the reference's start, the origin), yaw uniform in +-0.3 rad.
# The paper's wind (eq 5.50) and 120 s figure-8. Each controller takes the default parameter file.
samples: 200
seed: 2026
scenario: {duration_s: 120.0, wind: paper, trajectory: figure8}
dimensions:
  plant_scale.m: {uniform: [0.8, 1.2]}
  plant_scale.Ixx: {uniform: [0.8, 1.2]}
  plant_scale.Iyy: {uniform: [0.8, 1.2]}
  plant_scale.Izz: {uniform: [0.8, 1.2]}
  plant_scale.Ixz: {uniform: [0.8, 1.2]}
  plant_scale.hm: {uniform: [0.8, 1.2]}
  plant_scale.lm: {uniform: [0.8, 1.2]}
  plant_scale.ht: {uniform: [0.8, 1.2]}
  plant_scale.lt: {uniform: [0.8, 1.2]}
  plant_scale.Cm1: {uniform: [0.8, 1.2]}
  plant_scale.Cm3: {uniform: [0.8, 1.2]}
  plant_scale.Ct1: {uniform: [0.8, 1.2]}
  plant_scale.Ct3: {uniform: [0.8, 1.2]}
  plant_scale.Cqm: {uniform: [0.8, 1.2]}
  plant_scale.Dqm: {uniform: [0.8, 1.2]}
  plant_scale.Cqt: {uniform: [0.8, 1.2]}
  plant_scale.Dqt: {uniform: [0.8, 1.2]}
  plant_scale.Ma: {uniform: [0.8, 1.2]}
  plant_scale.Lb: {uniform: [0.8, 1.2]}
  initial_position.0: {uniform: [-3.5, 3.5]}
  initial_position.1: {uniform: [-3.5, 3.5]}
  initial_position.2: {uniform: [-0.5, 0.5]}
  initial_yaw: {uniform: [-0.3, 0.3]}
controllers:                     # every built-in law (the report pairs each against each other)
  - {name: smc}
  - {name: afsmc}
  - {name: ismc}
  - {name: pid}
