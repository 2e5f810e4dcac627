"""Device drivers of the CSEA knee (pure Python, no rclpy): EPOS over CANopen, brake through an
EPOS digital output, Razor IMU over serial, plus simulated devices that speak the same protocols.
See README.md in this folder."""
