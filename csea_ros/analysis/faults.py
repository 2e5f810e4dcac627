"""The faults of a recorded run: what the controller's supervisor latched (``controller_state``)
and what any node reported at ERROR on ``/diagnostics`` (the bridge's latched causes among them).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..safety.faults import REACTION, Fault, Reaction
from .bag import Run, TopicNotFoundError

ERROR_LEVEL = 2  # diagnostic_msgs/DiagnosticStatus.ERROR
MAX_LATCHED = len(Fault)


def recorded_faults(run: Run) -> list[dict[str, Any]]:
    """One entry per fault: ``source`` (node), ``name``, ``code`` (controller faults), ``t_s``
    (first seen, relative to the first joint state), ``reason``.  Empty for a clean run."""
    out: list[dict[str, Any]] = []
    try:
        t0 = int(run.times('joint_states')[0])
    except (TopicNotFoundError, IndexError):
        t0 = 0
    # the latched set (``faults_latched``); a passing gap's code is not a fault
    seen: set[int] = set()
    for slot in range(MAX_LATCHED):
        try:
            t_ns, codes = run.series('controller_state', f'faults_latched[{slot}]')
        except (TopicNotFoundError, KeyError, ValueError):
            break
        codes = np.nan_to_num(np.asarray(codes, dtype=float), nan=0.0).astype(int)
        if not np.any(codes):
            break
        for i in np.flatnonzero(codes > 0):
            code = int(codes[i])
            if code in seen:
                continue
            seen.add(code)
            name = Fault(code).name.lower() if code in Fault._value2member_map_ else str(code)
            out.append({'source': 'impedance_controller', 'name': name, 'code': code,
                        't_s': (int(t_ns[i]) - t0) * 1e-9, 'reason': ''})
    out.sort(key=lambda f: f['t_s'])
    try:
        messages = list(run.messages('/diagnostics'))
    except TopicNotFoundError:
        messages = []
    reasons: dict[tuple[str, str], tuple[int, str]] = {}
    for t, arr in messages:
        for st in arr.status:
            level = st.level if isinstance(st.level, int) else int.from_bytes(st.level, 'little')
            if level >= ERROR_LEVEL and st.message and st.message != 'ok':
                reasons.setdefault((st.name, st.message), (t, st.message))
    for (name, _msg), (t, message) in reasons.items():
        for entry in out:  # the controller's own statuses give its faults their reasons
            if name.startswith('impedance_controller') and entry['name'] in message \
                    and not entry['reason']:
                entry['reason'] = message
        if not name.startswith('impedance_controller'):
            out.append({'source': name, 'name': 'diagnostics_error', 'code': None,
                        't_s': (t - t0) * 1e-9, 'reason': message})
    # after the plant's last sample the run is over: a controller that waits for the nodes to
    # stop sees its input end (stale after 2 s) -- not a fault of the run
    try:
        t_end = (int(run.times('joint_states')[-1]) - t0) * 1e-9
        out = [f for f in out if f['t_s'] <= t_end]
    except (TopicNotFoundError, IndexError):
        pass
    return out


def acts(fault: dict[str, Any]) -> bool:
    """The fault changed what the device did (a degraded or passive reaction, or another
    node's ERROR); a refused brake lock is only recorded (impedance held that stance)."""
    code = fault.get('code')
    if code is None:
        return True
    return code not in Fault._value2member_map_ or REACTION.get(Fault(code), Reaction.PASSIVE) \
        > Reaction.NONE
