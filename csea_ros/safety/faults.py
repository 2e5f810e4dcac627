"""Fault codes and the reaction to each (README, "Safety supervisor").

The codes are those of ``csea_msgs/ControllerState`` (``FAULT_*``); a test keeps both in step.
"""
from __future__ import annotations

from enum import IntEnum


class Fault(IntEnum):
    NONE = 0
    STALE_STATE = 1  # joint state (or ground contact) missing longer than the stale limit
    STALE_REFERENCE = 2  # no reference for the sample's time longer than the stale limit
    BAD_INPUT = 3  # a non-finite or malformed input
    ESTOP = 4
    LIMIT = 5  # (kept for old recordings: a limit; the specific codes below replace it)
    OSCILLATION_IN_STANCE = 6  # an oscillation brought in from outside while the brake holds
    RANGE_OF_MOTION = 7  # knee outside its allowed range
    KNEE_VELOCITY = 8
    ACTUATOR_VELOCITY = 9  # actuator (motor speed / gear ratio) too fast
    SPRING_OVERLOAD = 10  # spring torque above tau_s,a
    MOTOR_CURRENT = 11  # commanded current above the peak current
    MOTOR_THERMAL = 12  # I2t: the winding at its continuous rating
    TRACKING_ERROR = 13  # actuator error too large for too long
    BRAKE_SLIP = 14  # the actuator moves while the brake holds
    BRAKE_REFUSED = 15  # a lock commanded far off or too fast


class Reaction(IntEnum):
    """What the device does while a fault is latched (the most severe latched fault decides)."""

    NONE = 0
    CURRENT_LIMITED = 1  # degraded: torque limited to the continuous current's
    NO_BRAKE = 2  # degraded: the brake released and unused, impedance control through stance
    PASSIVE = 3  # the passive fallback: stiffness and feed-forward ramp out, damping stays


REACTION: dict[Fault, Reaction] = {
    Fault.STALE_STATE: Reaction.PASSIVE,
    Fault.STALE_REFERENCE: Reaction.PASSIVE,
    Fault.BAD_INPUT: Reaction.PASSIVE,
    Fault.ESTOP: Reaction.PASSIVE,
    Fault.LIMIT: Reaction.PASSIVE,
    Fault.OSCILLATION_IN_STANCE: Reaction.NO_BRAKE,
    Fault.RANGE_OF_MOTION: Reaction.PASSIVE,
    Fault.KNEE_VELOCITY: Reaction.PASSIVE,
    Fault.ACTUATOR_VELOCITY: Reaction.PASSIVE,
    Fault.SPRING_OVERLOAD: Reaction.PASSIVE,
    Fault.MOTOR_CURRENT: Reaction.PASSIVE,
    Fault.MOTOR_THERMAL: Reaction.CURRENT_LIMITED,
    Fault.TRACKING_ERROR: Reaction.PASSIVE,
    Fault.BRAKE_SLIP: Reaction.NO_BRAKE,
    # the refusal itself is the reaction (impedance holds that stance); latched for the record
    Fault.BRAKE_REFUSED: Reaction.NONE,
}


def reaction_of(faults: set[Fault] | dict[Fault, str]) -> Reaction:
    """The reaction to a set of latched faults: the most severe one's."""
    return max((REACTION[f] for f in faults), default=Reaction.NONE)


def most_severe(faults: dict[Fault, str]) -> Fault:
    """The fault reported in ``fault_code``: the most severe reaction, then the first latched."""
    if not faults:
        return Fault.NONE
    worst = reaction_of(faults)
    return next(f for f in faults if REACTION[f] == worst)
