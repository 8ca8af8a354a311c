"""Shared pure pieces of heli-afsmc: Table 2 parameters, signal layouts, rotations, rates, scenarios.

Nothing in this package imports rclpy or ROS message types outside :mod:`heli_common.ros`, the
ROS layer the nodes use (tests/test_layering.py checks it).
"""
