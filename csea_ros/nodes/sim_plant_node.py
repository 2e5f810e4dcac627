"""``sim_plant``: the simulated test bench or orthosis, behind the topics of ``hardware_bridge``,
around :func:`csea_ros.model.simulation.prepare_run` (the plant, sensors and load of the
in-process ``simulate``, so a lockstep run reproduces it exactly).

    ros2 run csea_ros sim_plant --ros-args --params-file config/nodes/sim_plant.yaml

Clock modes (lockstep, real time), topics and QoS, the passive fallback:
``docs/nodes/sim_plant.md``.
"""
from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

from csea_msgs.msg import ActuatorCommand, GroundContact
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ..hardware.plant_shaft import PlantShaft
from ..model.params import ParameterError
from ..model.plant_io import GROUND_TRUTH_FIELDS, axis_angle_quaternion, measured_efforts
from ..model.simulation import RunSetup, diverged, prepare_run
from .common import (
    LOCKSTEP_DEPTH,
    READY_PREFIX,
    REALTIME_DEPTH,
    ModelParameters,
    clock_period_steps,
    declare_realtime_priority,
    main_for,
    parse_conditions,
    period_ns,
    reference_specs,
    reliable,
    require_nonnegative,
    run_specs,
    scenario_from_values,
    stamp_ns,
    system_specs,
)
from .law_msgs import law_from_command
from .timing import timing_stats

NODE_NAME = 'sim_plant'


def ground_truth_message() -> Float64MultiArray:
    """A sim/ground_truth message with its layout (built once, data filled per sample)."""
    gt = Float64MultiArray()
    gt.layout.dim = [MultiArrayDimension(label=','.join(GROUND_TRUTH_FIELDS),
                                         size=len(GROUND_TRUTH_FIELDS),
                                         stride=len(GROUND_TRUTH_FIELDS))]
    return gt


def _desc(text: str, kind: int, read_only: bool = True) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, type=kind, read_only=read_only)


class SimPlantNode(Node):
    """The ``sim_plant`` node (``docs/nodes/sim_plant.md``)."""
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.realtime_priority = declare_realtime_priority(self)
        s, d, b = (ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE,
                   ParameterType.PARAMETER_BOOL)
        self.declare_parameter('clock_mode', 'lockstep', _desc(
            'lockstep (publishes /clock, waits for each command) or realtime (wall timer)', s))
        self.declare_parameter('wait_for', [''], _desc(
            'lockstep start condition: pub:TOPIC:N (own publisher matched with N '
            'subscriptions), sub:TOPIC:N (own subscription matched with N publishers), '
            'node:NAME (NAME has signalled ready, see common.ReadyMarker)',
            ParameterType.PARAMETER_STRING_ARRAY))
        self.declare_parameter('start_settle_s', 0.3, _desc('wait after wait_for holds (s)', d))
        self.declare_parameter('start_timeout_s', 30.0, _desc('give up waiting to start (s)', d))
        self.declare_parameter('resend_after_s', 1.0, _desc(
            'lockstep: publish a sample again when its command has not come (wall s)', d))
        self.declare_parameter('publish_ground_truth', True, _desc(
            'publish sim/ground_truth', b))
        self.declare_parameter('stats_path', '', _desc(
            'realtime: write timing statistics (JSON) here at exit; empty: no file', s))
        self.declare_parameter('max_recorder_lag_s', 1.0, _desc(
            'lockstep: wait while the recorder (its ~/progress) is more than this far behind in '
            'sim time, so its queues never overflow (s); 0 = never wait', d))
        self.declare_parameter('linger_s', 0.5, _desc(
            'after the last step keep spinning this long before exiting (s)', d))
        self.declare_parameter('clock_period_s', 0.01, _desc(
            'lockstep: /clock is published every this many seconds of sim time (the whole '
            'control periods in it, at least every sample; the reference publishes ahead by '
            'twice this), and when a sample is published again and at the end', d))
        self.declare_parameter('imu_rate_hz', 50.0, _desc(
            'imu publishing rate (Hz; the Razor IMU streams at 50 Hz); 0 = every period.  '
            'Lockstep: on the stamp grid; each new IMU sample instead when the scenario models '
            'the IMU rate (params.sensors.imu_rate_hz)', d))
        self.declare_parameter('realtime_contact_heartbeat_s', 0.02, _desc(
            'realtime: ground_contact is published when it changes and at least this often '
            '(s); 0 = every period.  Lockstep publishes every period', d))
        mode = str(self.get_parameter('clock_mode').value)
        if mode not in ('lockstep', 'realtime'):
            raise ParameterError(f"clock_mode: expected 'lockstep' or 'realtime', got {mode!r}")
        self.lockstep = mode == 'lockstep'
        for name in ('start_settle_s', 'start_timeout_s', 'resend_after_s',
                     'linger_s', 'imu_rate_hz', 'realtime_contact_heartbeat_s',
                     'max_recorder_lag_s'):
            require_nonnegative(name, self.get_parameter(name).value)
        self.linger_s = float(self.get_parameter('linger_s').value)
        self.wait_for = parse_conditions(list(self.get_parameter('wait_for').value or []),
                                         ('pub', 'sub', 'node'))

        specs = system_specs() + reference_specs() + run_specs()
        self.params = ModelParameters(self, specs, lambda _n: True, self._build)
        self.setup: RunSetup = self.params.model
        sc = self.setup.scenario
        self.period_ns = period_ns(sc.params.controller.rate_hz)
        self.period_s = self.setup.period_s
        self.clock_every = clock_period_steps(float(self.get_parameter('clock_period_s').value),
                                              self.period_ns)
        self.stiffness = sc.params.actuator.stiffness_nm_per_rad
        self.plant = self.setup.make_plant()
        self.sensors = self.setup.make_sensors()
        # the device side of the command: the law evaluated every period on the freshest
        # measurement, its passive fallback and brake guard (csea_ros.model.device_law)
        self.device = self.setup.make_device()
        self._pending: tuple | None = None  # real time: (law, stamp) handed to the loop thread
        self._applied_brake = self.setup.starts_locked
        self._bad_commands = 0
        self.k = 0
        self.applied = 0.0
        self.finished = False
        self.exit_status = 0
        self._measured: tuple[float, float, float] | None = None
        self._sent_wall = 0.0
        self._started = False
        self._ready_since: float | None = None
        self._t_create = time.monotonic()
        self._resends = 0
        self._loop_start = 0.0
        self._loop_wall = 0.0

        qos = reliable(LOCKSTEP_DEPTH if self.lockstep else REALTIME_DEPTH)
        self.pub_js = self.create_publisher(JointState, 'joint_states', qos)
        self.pub_imu = self.create_publisher(Imu, 'imu', qos)
        self.pub_contact = self.create_publisher(GroundContact, 'ground_contact', qos)
        self.pub_truth = (self.create_publisher(Float64MultiArray, 'sim/ground_truth', qos)
                          if self.get_parameter('publish_ground_truth').value else None)
        self.pub_clock = self.create_publisher(ClockMsg, '/clock', qos) if self.lockstep else None
        self.max_recorder_lag_ns = int(float(self.get_parameter('max_recorder_lag_s').value)
                                       * 1e9)
        self._recorder_ns = -1  # sim time the recorder has written up to (its ~/progress)
        self._paused = False
        self._recorder_waits = 0
        self.sub_progress = self.create_subscription(
            ClockMsg, 'recorder/progress', self._on_recorder_progress, reliable(1)) \
            if self.lockstep and self.max_recorder_lag_ns > 0 else None
        self.sub_cmd = self.create_subscription(ActuatorCommand, 'actuator_command',
                                                self._on_command, reliable(100))
        # Messages built once and refilled per sample (publish serialises synchronously).
        self._js = JointState()
        self._js.name = ['knee', 'actuator']
        self._gc = GroundContact()
        self._imu = Imu()
        self._imu.header.frame_id = 'knee'
        self._imu.linear_acceleration_covariance[0] = -1.0
        self._gt = ground_truth_message()
        self._clock_msg = ClockMsg()
        imu_rate = float(self.get_parameter('imu_rate_hz').value)
        hb = float(self.get_parameter('realtime_contact_heartbeat_s').value)
        self._imu_every_ns = 0 if imu_rate <= 0 else int(round(1e9 / imu_rate))
        # lockstep with the IMU's sampling modelled (sensors.imu_rate_hz): its own samples
        self._imu_modelled = self.lockstep and sc.params.sensors.imu_rate_hz > 0
        self._contact_every_ns = 0 if self.lockstep or hb <= 0 else int(hb * 1e9)
        self._imu_next_ns = 0
        self._contact_next_ns = 0
        self._contact_last: bool | None = None
        self._contact_seq = self.setup.contact.tolist()
        self._load_seq = self.setup.load.tolist()
        self._t_seq = self.setup.t.tolist()
        self._dist_seq = self.setup.disturbance.tolist()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # realtime bookkeeping
        self._cmd: ActuatorCommand | None = None
        self._tick_wall: list[int] = []
        self._latency_ns: list[int] = []
        self._state_stamps: dict[int, int] = {}
        self._steady = steady
        self._system_time = not bool(self.get_parameter('use_sim_time').value)
        self._rt_thread: threading.Thread | None = None
        self._rt_stop = False
        # real time: the plant integrates wall time (PlantShaft with a clock, like the bridge's
        # simulated drive), sample index = plant time / T
        self._duration_s = self.setup.steps * self.period_s
        self._rt_index = 0
        self.shaft = None if self.lockstep else PlantShaft(
            self.plant, self.setup.load, self.period_s, clock=time.monotonic, max_gap_s=0.05)
        self.timer = self.create_timer(0.02, self._lockstep_watch, clock=steady)
        self.get_logger().info(
            f'{mode}: scenario {sc.name}, {self.setup.steps} steps of {self.period_s * 1e3:g} ms')

    # -- configuration ------------------------------------------------------------------------
    def _build(self, values: dict[str, Any]) -> RunSetup:
        return prepare_run(scenario_from_values(values, self.params_specs(values)))

    def params_specs(self, _values: dict[str, Any]) -> list:
        """The node's model parameters: system, reference and run settings."""
        return system_specs() + reference_specs() + run_specs()

    # -- publishing ---------------------------------------------------------------------------
    def _publish_sample(self, stamp: int, measured: tuple[float, float, float],
                        clock: bool = False) -> None:
        s = self.plant.state
        k = self.k if self.lockstep else self._rt_index
        a, v, knee = measured
        knee_effort, act_effort = measured_efforts(self.stiffness, a, knee, self.applied)
        sec, nsec = divmod(stamp, 1_000_000_000)
        contact = bool(self._contact_seq[k])
        # real time: contact on change plus a heartbeat (the controller bounds its age by
        # max_contact_age_s), imu at the IMU's rate; lockstep: every sample
        if (not self._contact_every_ns or contact is not self._contact_last
                or stamp >= self._contact_next_ns):
            gc = self._gc
            gc.header.stamp.sec, gc.header.stamp.nanosec = sec, nsec
            gc.contact = contact
            self.pub_contact.publish(gc)
            self._contact_last = contact
            self._contact_next_ns = stamp + self._contact_every_ns
        js = self._js
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        js.position = [knee, a]
        js.velocity = [s.knee_velocity, v]
        js.effort = [knee_effort, act_effort]
        self.pub_js.publish(js)
        if clock and k % self.clock_every == 0:
            self._publish_clock(stamp)
        if self._imu_modelled:
            send_imu = self.sensors.imu_fresh
        elif self.lockstep:  # on the stamp grid: deterministic
            send_imu = not self._imu_every_ns or stamp % self._imu_every_ns == 0
        else:
            send_imu = not self._imu_every_ns or stamp >= self._imu_next_ns
        if send_imu:
            imu = self._imu
            imu.header.stamp.sec, imu.header.stamp.nanosec = sec, nsec
            o = imu.orientation
            o.x, o.y, o.z, o.w = axis_angle_quaternion(knee)
            imu.angular_velocity.y = s.knee_velocity
            self.pub_imu.publish(imu)
            if self._imu_every_ns and not self.lockstep:  # own grid; after a stall from now
                nxt = self._imu_next_ns + self._imu_every_ns
                self._imu_next_ns = nxt if nxt > stamp else stamp + self._imu_every_ns
        if self.pub_truth is not None:
            gt = self._gt
            gt.data = [self._t_seq[k], s.actuator_angle, s.actuator_velocity,
                       s.knee_angle, s.knee_velocity, s.spring_torque, s.load_torque,
                       self._dist_seq[k], s.brake_activation, float(s.locked),
                       self.applied, float(k), float(sec), float(nsec)]
            self.pub_truth.publish(gt)

    def _publish_clock(self, ns: int) -> None:
        msg = self._clock_msg
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
        assert self.pub_clock is not None  # lockstep only
        self.pub_clock.publish(msg)

    # -- lockstep -----------------------------------------------------------------------------
    def _graph_ready(self) -> bool:
        pubs = {'joint_states': self.pub_js, 'imu': self.pub_imu,
                'ground_contact': self.pub_contact, 'sim/ground_truth': self.pub_truth,
                '/clock': self.pub_clock}
        for kind, topic, n in self.wait_for:
            if kind == 'node':
                count = self.count_subscribers(self.resolve_topic_name(READY_PREFIX + topic))
            elif kind == 'pub':
                pub = pubs.get(topic)
                if pub is None:
                    raise ParameterError(f'wait_for: sim_plant does not publish {topic!r}')
                count = pub.get_subscription_count()
            else:
                if topic != 'actuator_command':
                    raise ParameterError(f'wait_for: sim_plant does not subscribe {topic!r}')
                count = self.sub_cmd.get_publisher_count()
            if count < n:
                return False
        return self.sub_cmd.get_publisher_count() >= 1

    def _lockstep_watch(self) -> None:
        now = time.monotonic()
        if self.finished:  # done, or gave up waiting for the graph: say it once
            return
        if not self._started:
            if self._graph_ready():
                if self._ready_since is None:
                    self._ready_since = now
                if now - self._ready_since >= float(self.get_parameter('start_settle_s').value):
                    self._started = True
                    self._loop_start = time.monotonic()
                    self.get_logger().info('graph ready: starting')
                    if self.lockstep:
                        self._lockstep_publish()
                    else:
                        self.timer.cancel()
                        self._rt_thread = threading.Thread(target=self._realtime_loop,
                                                           daemon=True, name='plant-loop')
                        self._rt_thread.start()
            elif now - self._t_create > float(self.get_parameter('start_timeout_s').value):
                self.get_logger().error(f'graph not ready after start_timeout_s: {self.wait_for}')
                self.exit_status = 1
                self.finished = True
            return
        if self._paused:  # waiting for the recorder (its progress may also stop coming)
            if not self._recorder_behind():
                self._resume()
            return
        if now - self._sent_wall > float(self.get_parameter('resend_after_s').value):
            self._resends += 1
            self.get_logger().warning(f'no command for step {self.k}: publishing it again')
            self._lockstep_publish(resend=True)

    def _lockstep_publish(self, resend: bool = False) -> None:
        stamp = self.k * self.period_ns
        if not resend:
            self._measured = self.sensors.measure(self.plant.state)
        # the controller's inputs first (contact, joint state: the critical path), then /clock
        # (the reference is a sample ahead, the recorder logs it), imu and the ground truth
        assert self._measured is not None  # measured before the first tick
        self._publish_sample(stamp, self._measured, clock=not resend)
        if resend:  # the reference may wait for a tick: one now
            self._publish_clock(stamp)
        self._sent_wall = time.monotonic()

    def _on_command(self, msg: ActuatorCommand) -> None:
        if self.lockstep:
            self._lockstep_command(msg)
        else:
            # one assignment: the loop thread takes the pair whole
            self._pending = (self._law(msg), stamp_ns(msg.header.stamp))
            self._latency_ns.append(self._now_ns() - stamp_ns(msg.header.stamp))

    def _lockstep_command(self, msg: ActuatorCommand) -> None:
        if not self._started or self.finished or stamp_ns(msg.header.stamp) != \
                self.k * self.period_ns:
            return
        k = self.k
        stamp = k * self.period_ns
        self.device.command(self._law(msg), stamp)
        assert self._measured is not None
        out = self.device.step(stamp, *self._measured)
        torque, brake = out.torque_nm, out.brake_engage
        self.plant.advance(self.period_s, torque, brake, self._load_seq[k],
                           self._load_seq[k + 1])
        self.applied = torque
        self.k += 1
        if self.k >= self.setup.steps or diverged(self.plant.state):
            self._publish_clock(self.k * self.period_ns)
            self._loop_wall = time.monotonic() - self._loop_start
            self.get_logger().info(f'finished after {self.k} steps in {self._loop_wall:.2f} s '
                                   f'({self._resends} resends)')
            self.finished = True
            return
        if self._recorder_behind():
            self._paused = True
            self._recorder_waits += 1
            return
        self._lockstep_publish()

    def _recorder_behind(self) -> bool:
        """Lockstep: the next sample would put the recorder more than max_recorder_lag_s
        behind (only while a recorder publishes its progress)."""
        return (self.sub_progress is not None
                and self.k * self.period_ns - self._recorder_ns > self.max_recorder_lag_ns
                and self.sub_progress.get_publisher_count() > 0)

    def _on_recorder_progress(self, msg: ClockMsg) -> None:
        self._recorder_ns = stamp_ns(msg.clock)
        if self._paused and not self._recorder_behind():
            self._resume()

    def _resume(self) -> None:
        self._paused = False
        self._lockstep_publish()

    def _now_ns(self) -> int:
        """The node clock (ROS time) in ns; without sim time that is the system clock, read
        directly (an rclpy Clock.now() costs a Time object per call)."""
        if self._system_time:
            return time.time_ns()
        return self.get_clock().now().nanoseconds

    def _law(self, msg: ActuatorCommand) -> Any:
        """The command's law; None (the device goes passive) for a command without one or a bad
        one (reported)."""
        try:
            return law_from_command(msg)
        except ValueError as exc:
            self._bad_commands += 1
            self.get_logger().error(f'actuator_command rejected ({exc}): passive',
                                    throttle_duration_sec=1.0)
            return None

    # -- real time ----------------------------------------------------------------------------
    def _realtime_loop(self) -> None:
        """Real time: a thread of its own on the monotonic clock with absolute deadlines (an
        executor timer shares the thread with every subscription and lost a third of the 1 kHz
        ticks on this machine); the executor thread only takes the commands in.  After a stall
        of more than one period the deadlines restart from now (no burst of ticks)."""
        period = self.period_s
        next_t = time.monotonic()
        while not self.finished and not self._rt_stop:
            try:
                self._realtime_tick()
            except Exception as exc:  # the loop must not die silently: end the run, exit 1
                self.get_logger().error(f'real-time loop failed: {exc!r}')
                self.exit_status = 1
                self.finished = True
                return
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -period:
                next_t = time.monotonic()

    def _realtime_tick(self) -> None:
        if self.finished:
            return
        wall = time.monotonic_ns()
        self._tick_wall.append(wall)
        if self.k > 0:
            # the wall time since the last tick with the torque of the last tick (a late tick
            # holds it longer, as on the bench; capped): the plant keeps time with the
            # reference and the controller
            assert self.shaft is not None  # real time only
            self.shaft.advance(self.applied, self._applied_brake, self.period_s)
            if self.shaft.time_s >= self._duration_s - 0.5 * self.period_s or \
                    diverged(self.plant.state):
                self._loop_wall = time.monotonic() - self._loop_start
                self.finished = True
                return
        assert self.shaft is not None
        self._rt_index = min(int(round(self.shaft.time_s / self.period_s)), self.setup.steps)
        measured = self.sensors.measure(self.plant.state)
        now = self._now_ns()
        self._publish_sample(now, measured)
        pending, self._pending = self._pending, None
        if pending is not None:
            self.device.command(*pending)
        out = self.device.step(now, *measured)
        self.applied, self._applied_brake = out.torque_nm, out.brake_engage
        self.k += 1

    def close(self) -> None:
        """Stop the real-time loop and write the timing figures to ``stats_path``."""
        self._rt_stop = True
        if self._rt_thread is not None and self._rt_thread.is_alive():
            self._rt_thread.join(timeout=2.0)
        path = str(self.get_parameter('stats_path').value)
        if not path:
            return
        if self.lockstep:
            sim = self.k * self.period_s
            stats = {'steps': self.k, 'loop_wall_s': self._loop_wall, 'resends': self._resends,
                     'recorder_waits': self._recorder_waits,
                     'real_time_factor': sim / self._loop_wall if self._loop_wall else None}
        else:
            stats = timing_stats(self._tick_wall, self._latency_ns, self.period_ns)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(stats, indent=2))


def main(args: list[str] | None = None) -> int:
    # real time: the loop thread and the executor thread hand the GIL over; a shorter switch
    # interval than the default 5 ms keeps a tick from waiting for a callback (as in the bridge)
    """Entry point of the ``sim_plant`` executable; returns the exit status."""
    sys.setswitchinterval(0.0005)
    return main_for(SimPlantNode, NODE_NAME, __doc__, args)


if __name__ == '__main__':
    sys.exit(main())
