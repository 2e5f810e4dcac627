"""csea_ros: the knee of a gait-assistive orthosis with a clutchable series elastic actuator."""
__version__ = '0.1.0'
