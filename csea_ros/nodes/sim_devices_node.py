"""``sim_devices``: the bridge's simulated EPOS and Razor in a process of their own, on the
loopback CAN bus between processes (``csea_udp``), so that ``hardware_bridge`` pays for its
own end of the bus only, as on the rig.

    ros2 run csea_ros sim_devices --ros-args --params-file F

Parameters, topics, fault injection and the end of a run: ``docs/nodes/sim_devices.md``.
"""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from csea_msgs.msg import GroundContact
from csea_msgs.srv import InjectFault
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from ..hardware.can_udp import INTERFACE as UDP_INTERFACE
from ..model.params import ParameterError
from .common import Component, declare_realtime_priority, reliable, set_stamp
from .hardware_bridge_node import (
    CONTACT_HEARTBEAT_S,
    PARAMS,
    BridgeConfig,
    SimulatedDevices,
    _descriptor,
    scenario_setup,
    truth_data,
)
from .sim_plant_node import ground_truth_message

NODE_NAME = 'sim_devices'
#: a run ends by the wall clock at most this long after its length (as the bridge's own)
RUN_END_GRACE_S = 2.0
#: logged once the plant has run sim.duration_s (csea-run ends the run on it)
RUN_OVER_LOG = 'simulated run finished'
#: logged once the devices answer (csea-run starts the bridge after it)
UP_LOG = 'simulated devices up'


class _ObservedShaft:
    """The simulated drive's shaft, with ``after_advance`` called after every SYNC's step (in
    the CAN notifier thread of the SYNC)."""

    def __init__(self, shaft: Any, after_advance: Any) -> None:
        self._shaft = shaft
        self._after = after_advance

    def advance(self, output_torque_nm: float, brake_engaged: bool, dt_s: float) -> None:
        self._shaft.advance(output_torque_nm, brake_engaged, dt_s)
        self._after()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._shaft, name)


class SimDevicesNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.realtime_priority = declare_realtime_priority(self)
        for p in PARAMS:
            self.declare_parameter(p.name, p.default, _descriptor(p))
        self.declare_parameter('imu_link', '', ParameterDescriptor(
            description='make this path a symbolic link to the simulated IMU\'s pty (the '
            'bridge\'s serial.port); empty: only logged', type=ParameterType.PARAMETER_STRING,
            read_only=True))
        values = {p.name: self.get_parameter(p.name).value for p in PARAMS}
        values['sim.set'] = [s for s in (values['sim.set'] or []) if s]
        values['simulated_devices'] = True  # what this node is
        if values['can.interface'] != UDP_INTERFACE:
            raise ParameterError(f"can.interface: the simulated devices in a process of their "
                                 f"own need {UDP_INTERFACE!r} (a bus between processes), got "
                                 f"{values['can.interface']!r}")
        cfg = BridgeConfig.from_values(values)
        self.period_s = 1.0 / float(values['control_rate_hz'])
        self.setup, self.model_params = scenario_setup(self, values)
        self.duration_s = float(values['sim.duration_s'])
        self.link = str(self.get_parameter('imu_link').value).strip()
        self.finished = False
        self.run_over = False
        self._first_sync: float | None = None  # monotonic time of the first SYNC
        self.exit_status = 0
        self.linger_s = 0.3
        qos = reliable(100)
        self.pub_truth = self.create_publisher(Float64MultiArray, 'sim/ground_truth', qos)
        self.pub_contact = self.create_publisher(GroundContact, 'ground_contact', qos)
        self._gt = ground_truth_message()
        self._gc = GroundContact()
        self._contact_last: bool | None = None
        self._contact_next_ns = 0
        self.sim = SimulatedDevices(self.setup, cfg)
        self.sim.epos.shaft = _ObservedShaft(self.sim.shaft, self._after_sync)
        self.sim.start()
        self._link_pty()
        self.create_service(InjectFault, '~/inject', self._on_inject)
        if self.duration_s > 0:
            from rclpy.clock import Clock, ClockType
            self.create_timer(0.5, self._check_wall_clock,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'{UP_LOG}: EPOS node {cfg.epos.node_id} on {UDP_INTERFACE} '
            f'{cfg.epos.channel}, IMU {self.sim.razor_port}'
            + (f' (linked at {self.link})' if self.link else '')
            + f', scenario {self.setup.scenario.name}')

    def _link_pty(self) -> None:
        if not self.link:
            return
        tmp = Path(f'{self.link}.{os.getpid()}')
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(self.sim.razor_port)
        tmp.replace(self.link)  # atomic: the bridge never sees a missing link

    def _after_sync(self) -> None:
        """In the SYNC's thread: the truth of the state the drive just reported, the contact,
        and the end of the run."""
        if self.finished:  # closing
            return
        if self._first_sync is None:
            self._first_sync = time.monotonic()
        stamp = time.time_ns()
        sampled = self.sim.shaft.sampled()
        k = sampled[0]
        contact = bool(self.setup.contact[min(k, self.setup.contact.size - 1)])
        if contact is not self._contact_last or stamp >= self._contact_next_ns:
            set_stamp(self._gc.header.stamp, stamp)
            self._gc.contact = contact
            self.pub_contact.publish(self._gc)
            self._contact_last = contact
            self._contact_next_ns = stamp + int(CONTACT_HEARTBEAT_S * 1e9)
        self._gt.data = truth_data(self.setup, self.sim.shaft, sampled, self.period_s, stamp)
        self.pub_truth.publish(self._gt)
        if not self.run_over and self.duration_s > 0 and \
                self.sim.shaft.time_s >= self.duration_s - 0.5 * self.period_s:
            self.run_over = True
            self.get_logger().info(f'{RUN_OVER_LOG} after {self.sim.shaft.time_s:.3f} s '
                                   f'({self.sim.shaft.steps} SYNCs)')

    def _check_wall_clock(self) -> None:
        """A drive that stops getting SYNCs (a fault, a dead bridge) stops the plant's time:
        the run still ends RUN_END_GRACE_S of wall time after its length."""
        t0 = self._first_sync
        if self.run_over or t0 is None or \
                time.monotonic() - t0 < self.duration_s + RUN_END_GRACE_S:
            return
        self.run_over = True
        self.get_logger().error(f'{RUN_OVER_LOG} by the wall clock after '
                                f'{time.monotonic() - t0:.1f} s with the plant at '
                                f'{self.sim.shaft.time_s:.3f} s')

    def _on_inject(self, request: InjectFault.Request, response: InjectFault.Response
                   ) -> InjectFault.Response:
        try:
            response.message = self.sim.inject(request.fault, request.emcy_code)
            response.success = True
            self._link_pty()  # 'clear' after 'imu_unplug' starts the IMU on a new pty
        except ValueError as exc:
            response.success, response.message = False, str(exc)
        self.get_logger().warning(f'inject {request.fault!r}: {response.message}')
        return response

    def close(self) -> None:
        self.finished = True  # no more publishing from the SYNC thread
        self.sim.stop()
        if self.link:
            Path(self.link).unlink(missing_ok=True)


# how this node runs, alone (main) or composed (knee_container)
COMPONENT = Component(SimDevicesNode, NODE_NAME, __doc__)


def main(args: list[str] | None = None) -> int:
    import sys
    sys.setswitchinterval(0.0005)  # the SYNC handler and the executor share the GIL
    return COMPONENT.main(args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
