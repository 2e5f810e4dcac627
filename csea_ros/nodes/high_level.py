"""The high-level interface of the knee, as ROS plumbing around
:class:`csea_ros.gait.session.Session` (mounted in the ``reference`` node when
``high_level.enabled`` is true).

Why in the reference node: the interface changes the reference, and only the reference node
knows which samples it has already published (they are never changed: a command takes effect
from the first sample not yet published, so the reference stays continuous); a node of its own
would need a second channel into the reference node and a second copy of its state.

Names (relative, under ``high_level/``):

* action ``high_level/walk`` (csea_msgs/action/Walk): walk from standing, N cycles or until
  cancelled; feedback at ``state_rate_hz``; the result says how it ended.  A goal that is not
  valid now (not standing in MODE_GAIT, period out of range) is rejected; the reason is in
  ``high_level/state.last_refusal`` and the log (an action's rejection carries no text).
* services ``high_level/set_mode``, ``high_level/set_gait_parameters``,
  ``high_level/stop_walking``: ``accepted`` and ``reason``; a refused command changes nothing.
* ``high_level/state`` (csea_msgs/HighLevelState) at ``state_rate_hz`` of reference time.
* subscribes ``gait_phase`` (csea_msgs/GaitPhase): a transition into STANCE is the person's heel
  strike, one out of it the toe off (at the message's stamp), fed to the cadence estimator.
  In lockstep the reference's tick k waits for the ``gait_phase`` estimate stamped k T, so the
  heel strikes the reference acts on, and the times it acts, are the same in every run.

An impedance set other than ``default`` is recorded and reported; sending its gains to the
controller is not done yet (see the README).
"""
from __future__ import annotations

import math
from typing import Any

from csea_msgs.action import Walk
from csea_msgs.msg import GaitPhase, HighLevelState
from csea_msgs.srv import SetGaitParameters, SetMode, StopWalking
from rclpy.action import ActionServer, CancelResponse, GoalResponse

from ..gait.session import Mode, Refused, Session, WalkState
from .common import LOCKSTEP_DEPTH, reliable, set_stamp, stamp_ns

STANCE = 1


def _time_s(stamp: Any) -> float:
    return stamp_ns(stamp) * 1e-9


class HighLevelInterface:
    """Services, action, state topic and heel strikes of the session, for the reference node.

    ``earliest`` returns the reference time (s) of the first sample not yet published."""

    def __init__(self, node: Any, session: Session, lockstep: bool, earliest,
                 state_rate_hz: float = 10.0) -> None:
        self.node, self.session, self.lockstep = node, session, lockstep
        self.earliest = earliest
        self.state_period_s = 1.0 / state_rate_hz
        self.next_state_s = 0.0
        self.pub = node.create_publisher(HighLevelState, 'high_level/state', reliable(100))
        self.last_phase: int | None = None
        # (stamp s, heel_strike | toe_off) not yet given to the session
        self.heel_strikes: list[tuple[float, str]] = []
        self.gait_phase_ns = -1  # newest gait_phase stamp (lockstep gating)
        self.sub = node.create_subscription(GaitPhase, 'gait_phase', self._on_gait_phase,
                                            reliable(LOCKSTEP_DEPTH if lockstep else 100))
        node.create_service(SetMode, 'high_level/set_mode', self._on_set_mode)
        node.create_service(SetGaitParameters, 'high_level/set_gait_parameters',
                            self._on_set_gait)
        node.create_service(StopWalking, 'high_level/stop_walking', self._on_stop)
        self.goal: Any = None  # the active walk goal handle
        self.goal_steps = 0
        self.goal_started_s = 0.0
        self.goal_done: tuple[bool, int, str] | None = None
        self.action = ActionServer(node, Walk, 'high_level/walk', execute_callback=self._result,
                                   goal_callback=self._on_goal,
                                   handle_accepted_callback=self._on_accepted,
                                   cancel_callback=self._on_cancel)

    # -- inputs -----------------------------------------------------------------------------
    def _on_gait_phase(self, msg: GaitPhase) -> None:
        phase = int(msg.phase)
        if phase == STANCE and self.last_phase not in (None, STANCE):
            self.heel_strikes.append((_time_s(msg.header.stamp), 'heel_strike'))
        elif phase != STANCE and phase != 0 and self.last_phase == STANCE:
            self.heel_strikes.append((_time_s(msg.header.stamp), 'toe_off'))
        self.last_phase = phase
        self.gait_phase_ns = max(self.gait_phase_ns, stamp_ns(msg.header.stamp))
        self.node.on_gait_phase()

    def ready_for(self, tick_ns: int) -> bool:
        """Lockstep: the gait phase up to this tick is known."""
        return not self.lockstep or self.gait_phase_ns >= tick_ns

    def update(self, t_s: float, known_until_s: float, stamp_ns_: int) -> None:
        """Before the samples from ``t_s`` on: heel strikes stamped up to ``known_until_s``,
        due commands, the state and the walk's feedback (at reference time ``t_s``)."""
        s = self.session
        s.advance(t_s)
        while self.heel_strikes and self.heel_strikes[0][0] <= known_until_s:
            t_ev, kind = self.heel_strikes.pop(0)
            if kind == 'heel_strike':
                s.heel_strike(t_ev, t_s)
            else:
                s.toe_off(t_ev, t_s)
        if t_s + 1e-9 >= self.next_state_s:
            self.next_state_s = (math.floor(t_s / self.state_period_s + 1e-9) + 1) \
                * self.state_period_s
            self._publish_state(t_s, stamp_ns_)

    def _publish_state(self, t_s: float, stamp: int) -> None:
        st = self.session.state(t_s)
        msg = HighLevelState(**st)
        set_stamp(msg.header.stamp, stamp)
        self.pub.publish(msg)
        g = self.goal
        if g is None:
            return
        if not g.is_active:
            self.goal = None
            return
        fb = Walk.Feedback(steps_done=st['steps_done'], walk_state=st['walk_state'],
                           cycle_period_s=st['cycle_period_s'],
                           estimated_cycle_period_s=st['estimated_cycle_period_s'],
                           phase_error_cycles=st['phase_error_cycles'])
        g.publish_feedback(fb)
        if not self.session.walking and self.session.walk_state(t_s) == WalkState.STANDING \
                and t_s > self.goal_started_s:
            self.goal_done = (True, self._steps(t_s), 'standing at a heel strike')
            g.execute()

    def _steps(self, t_s: float) -> int:
        return max(0, int(math.floor(self.session.phase(t_s) - self.session.walk_start_phase
                                     + 1e-9)))

    # -- the action ---------------------------------------------------------------------------
    def _on_goal(self, goal: Walk.Goal) -> GoalResponse:
        t = self.earliest()
        try:
            if self.goal is not None and self.goal.is_active:
                raise Refused('walk: another walk goal is active')
            self.session._validate(t, 'walk', (int(goal.steps), float(goal.cycle_period_s),
                                               bool(goal.follow_person)))
        except Refused as exc:
            self.session.last_refusal = str(exc)
            self.node.get_logger().warning(f'walk goal rejected: {exc}')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle: Any) -> None:
        g = handle.request
        t = self.earliest()
        try:
            self.session.request(t, 'walk', int(g.steps), float(g.cycle_period_s),
                                 bool(g.follow_person), apply_at=_time_s(g.apply_at))
        except Refused as exc:
            self.goal, self.goal_done = handle, (False, 0, str(exc))
            handle.execute()
            return
        self.goal, self.goal_steps = handle, int(g.steps)
        self.goal_started_s = max(t, _time_s(g.apply_at))
        self.goal_done = None

    def _on_cancel(self, _handle: Any) -> CancelResponse:
        t = self.earliest()
        try:
            self.session.request(t, 'stop')
        except Refused as exc:
            if 'not walking' not in str(exc) and 'already stopping' not in str(exc):
                return CancelResponse.REJECT
        return CancelResponse.ACCEPT

    def _result(self, handle: Any) -> Walk.Result:
        done = self.goal_done or (False, 0, 'ended')
        if handle.is_cancel_requested:
            handle.canceled()
            reason = f'cancelled; {done[2]}'
        elif done[0]:
            handle.succeed()
            reason = done[2]
        else:
            handle.abort()
            reason = done[2]
        if self.goal is handle:
            self.goal = None
        return Walk.Result(completed=bool(done[0]), steps_done=int(done[1]), reason=reason)

    # -- services -------------------------------------------------------------------------------
    def _answer(self, response: Any, command: str, *args, apply_at: Any = None) -> Any:
        try:
            self.session.request(self.earliest(), command, *args,
                                 apply_at=0.0 if apply_at is None else _time_s(apply_at))
            response.accepted, response.reason = True, ''
        except Refused as exc:
            response.accepted, response.reason = False, str(exc)
            self.node.get_logger().warning(f'{command} refused: {exc}')
        return response

    def _on_set_mode(self, req: SetMode.Request, resp: SetMode.Response) -> Any:
        return self._answer(resp, 'mode', int(req.mode), float(req.hold_angle_rad),
                            float(req.sine_amplitude_rad), float(req.sine_frequency_hz),
                            float(req.transition_s), apply_at=req.apply_at)

    def _on_set_gait(self, req: SetGaitParameters.Request,
                     resp: SetGaitParameters.Response) -> Any:
        t = self.earliest()
        steps: list[tuple[str, tuple[Any, ...]]] = []
        if req.cycle_period_s:
            steps.append(('period', (float(req.cycle_period_s), bool(req.follow_person))))
        if req.subject_mass_kg:
            steps.append(('mass', (float(req.subject_mass_kg),)))
        if req.impedance_set:
            steps.append(('impedance', (str(req.impedance_set),)))
        if not steps:
            resp.accepted, resp.reason = False, 'nothing to change'
            return resp
        try:  # all or nothing: every part is validated before any is applied
            for name, args in steps:
                self.session._validate(t, name, args)
        except Refused as exc:
            self.session.last_refusal = str(exc)
            resp.accepted, resp.reason = False, str(exc)
            return resp
        for name, args in steps:
            self._answer(resp, name, *args, apply_at=req.apply_at)
        return resp

    def _on_stop(self, req: StopWalking.Request, resp: StopWalking.Response) -> Any:
        self._answer(resp, 'stop', apply_at=req.apply_at)
        end = self.session.stop_end_s
        resp.standing_at_s = float(end) if resp.accepted and end is not None else 0.0
        return resp


__all__ = ['HighLevelInterface', 'Mode']
