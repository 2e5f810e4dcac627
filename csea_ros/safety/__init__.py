"""The safety supervisor: limits, latched faults and their reactions, the motor's I2t model,
the stance-oscillation detector and the passivity energy tank.  Pure Python, no ROS: the
controller node runs it every period, the hardware bridge uses its fault table as the last line.
"""
