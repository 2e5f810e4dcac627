"""A test-side rclpy node in a context and domain of its own that commands the actuator: it
publishes ``actuator_command`` (``torque``, ``brake``) at ~200 Hz while ``sending``, spun on a
thread of its own.  Each command is a law (csea_ros.model.device_law) that applies the torque
as feed-forward with no stiffness and no damping for ``LAW_HORIZON_S``, so past it the device's
passive fallback gives zero torque; with ``brake`` the knots are stance, at the setpoint
:meth:`CommandSource.setpoint_angle` (the device locks only near it).  The bridge and sim_plant
tests add their subscriptions and call :meth:`CommandSource.start`.  Import after
``pytest.importorskip('rclpy')``."""
from __future__ import annotations

import os
import threading
import time

import rclpy
from csea_msgs.msg import ActuatorCommand
from rclpy.executors import SingleThreadedExecutor

from csea_ros.model.device_law import DeviceLaw
from csea_ros.nodes.common import reliable
from csea_ros.nodes.law_msgs import fill_command

SEND_PERIOD_S = 0.005
LAW_HORIZON_S = 0.5


class CommandSource:
    def __init__(self, domain: int, name: str) -> None:
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.lock = threading.Lock()
        self.torque = 0.0
        self.brake = False
        self.sending = False
        self.pub = self.node.create_publisher(ActuatorCommand, 'actuator_command', reliable(100))
        self._run = True
        self._threads = [threading.Thread(target=self._spin, daemon=True),
                         threading.Thread(target=self._send, daemon=True)]

    def start(self) -> None:
        """Spin and send (once the subclass has made its subscriptions)."""
        for t in self._threads:
            t.start()

    def setpoint_angle(self) -> float:
        """The actuator setpoint of the law (rad); the tests that brake override it."""
        return 0.0

    def _spin(self) -> None:
        while self._run:
            self.ex.spin_once(timeout_sec=0.02)

    def _send(self) -> None:
        while self._run:
            if self.sending:
                msg = ActuatorCommand()
                msg.header.stamp = self.node.get_clock().now().to_msg()
                msg.motor_torque = self.torque
                msg.brake_engage = self.brake
                msg.mode = ActuatorCommand.MODE_BRAKE if self.brake else \
                    ActuatorCommand.MODE_IMPEDANCE
                state = 1 if self.brake else 2
                angle = self.setpoint_angle()
                fill_command(msg, DeviceLaw(LAW_HORIZON_S, LAW_HORIZON_S, [angle, angle],
                                            [0.0, 0.0], [self.torque, self.torque],
                                            [state, state], [0.0] * 4, [0.0] * 4, [0.0] * 4,
                                            300.0, 100.0))
                self.pub.publish(msg)
            time.sleep(SEND_PERIOD_S)

    def close(self) -> None:
        self._run = False
        for t in self._threads:
            if t.is_alive():
                t.join(2)
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
