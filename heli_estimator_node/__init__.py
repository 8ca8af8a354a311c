"""heli_estimator_node: the EKF that fuses a vehicle's sensors into the estimate the controller reads."""
