"""Pure model code of the thesis (numpy/scipy only; nothing here imports rclpy)."""
