# `heli-afsmc sweep config/sweeps/suites.yaml --out out/suites`: every law flying on the estimate of
# each sensor suite (heli_estimator_node's EKF; sensors: {suite: ...}, its figures cited in
# heli_common/scenario.py) over the +-20 % parameter-uncertainty class of robustness.yaml (the same
# dimensions), from starts within 5 m of the path's start. The suite is a grid dimension: sample i
# flies suite i mod 3, so each suite has its own plants (pairing is across the laws of a sample, not
# across suites; `heli-afsmc study robustness` pairs the suites on the same plants, and
# robustness.yaml is the perfect suite). Each sample's own seed is its sensors' seed (seed_keys).
# Metrics are on the true state.
samples: 60
seed: 2026
scenario: {duration_s: 120.0, wind: paper, trajectory: figure8}
seed_keys: [sensors.seed]
dimensions:
  sensors: {grid: [{suite: mocap}, {suite: rtk_gps_ins}, {suite: gps_ins}]}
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
controllers:                     # every built-in law
  - {name: smc}
  - {name: afsmc}
  - {name: ismc}
  - {name: pid}
