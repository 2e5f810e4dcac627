"""Gait-phase detection latency and the phase error of the reference that follows the person,
for cycle times 1.0-3.0 s and subject masses 60-90 kg (Table 5.1), with and without sensor noise.

The simulated person (csea_ros.gait.person) walks each cycle time with a stride-to-stride
variability of 3 % (a new cycle period every cycle, ramped over one cycle); a detector
(csea_ros.gait.detectors) sees its vertical force or its knee angle and rate at 1 kHz; the
session (csea_ros.gait.session) gets the detected heel strikes and toe offs 20 ms after they
are recognised (the gait_phase -> reference hop in the graph) and follows.  Figures: heel-strike
detection latency (recognised minus true heel strike), the stamp's error, and the reference's
phase error against the person's true phase (% of a cycle) after the first two cycles.

Noise (with): 20 N rms on the force (a load cell in a shoe), the thesis's IMU noise on the knee
angle (section 6.5: 0.0447 rad rms) and 0.05 rad/s on the rate.

    python benchmarks/bench_gait_phase.py [--quick]     -> benchmarks/results/gait_phase.json, .png
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from csea_ros.gait.detectors import DetectorParams, EventKind, GaitSample, make_detector  # noqa
from csea_ros.gait.person import SessionEvent, SessionPlan, SimulatedPerson  # noqa: E402
from csea_ros.gait.reference import GaitShape  # noqa: E402
from csea_ros.gait.session import Session, SessionParams  # noqa: E402
from csea_ros.model.gait import load_gait_model  # noqa: E402
from csea_ros.paths import config_dir  # noqa: E402

T = 0.001
HOP_S = 0.02
GAIT = load_gait_model(config_dir() / 'gait' / 'fukuchi2018_fourier.yaml')


def person_for(period: float, mass: float, cycles: int, rng: np.random.Generator):
    events = [SessionEvent(0.5, 'walk', period)]
    t = 0.5 + period
    for _ in range(cycles):
        p = float(np.clip(period * (1 + 0.03 * rng.standard_normal()), 1.0, 3.0))
        events.append(SessionEvent(t, 'cadence', p))
        t += p
    plan = SessionPlan(tuple(events), mass, transition_cycles=1.0).validate()
    return SimulatedPerson(GAIT, mass, plan.profile()), t


def one(detector: str, period: float, mass: float, noise: bool, cycles: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    person, end = person_for(period, mass, cycles, rng)
    t = np.arange(0.0, end, T)
    force = person.vertical_force_n(t)
    knee, rate = person.knee(t)
    if noise:
        force = force + rng.normal(0.0, 20.0, t.shape)
        knee = knee + rng.normal(0.0, 0.0447, t.shape)
        rate = rate + rng.normal(0.0, 0.05, t.shape)
    det = make_detector(DetectorParams(detector), T)
    session = Session(SessionParams(initial_cycle_period_s=period),
                      GaitShape(GAIT, mass, 296.0, 0.5))
    session.request(0.0, 'walk', 0, period, True, apply_at=0.5)
    pending: list = []
    events = []
    tick = 10  # the reference's 10 ms tick
    for i in range(t.size):
        ti = float(t[i])
        for e in det.update(GaitSample(ti, float(force[i]), float(knee[i]), float(rate[i]))):
            events.append(e)
            pending.append(e)
        if i % tick == 0:
            session.advance(ti)
            while pending and pending[0].detected_s + HOP_S <= ti:
                e = pending.pop(0)
                if e.kind == EventKind.HEEL_STRIKE:
                    session.heel_strike(e.t_s, ti)
                else:
                    session.toe_off(e.t_s, ti)
    truth = person.heel_strikes(t)
    hs = [e for e in events if e.kind == EventKind.HEEL_STRIKE]
    lat, err, missed, extra = [], [], 0, 0
    for tt in truth:
        near = [e for e in hs if abs(e.t_s - tt) < 0.25 * period]
        if not near:
            missed += 1
            continue
        extra += len(near) - 1
        lat.append(near[0].detected_s - tt)
        err.append(near[0].t_s - tt)
    phase_err = session.profile.evaluate(t)[0] - person.phase(t)
    after = t > 0.5 + 2 * period
    pe = np.abs(phase_err[after]) * 100.0
    return {'detector': detector, 'cycle_period_s': period, 'mass_kg': mass, 'noise': noise,
            'heel_strikes': int(truth.size), 'missed': missed, 'extra': extra,
            'latency_ms_mean': 1e3 * float(np.mean(lat)) if lat else None,
            'latency_ms_max': 1e3 * float(np.max(lat)) if lat else None,
            'stamp_error_ms_mean': 1e3 * float(np.mean(err)) if err else None,
            'phase_error_pct_rms': float(np.sqrt(np.mean(pe ** 2))),
            'phase_error_pct_max': float(np.max(pe))}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--quick', action='store_true', help='fewer cycles and cases')
    args = ap.parse_args()
    periods = [1.0, 2.0, 3.0] if args.quick else [1.0, 1.5, 2.0, 2.5, 3.0]
    masses = [60.0, 90.0] if args.quick else [60.0, 75.0, 90.0]
    cycles = 6 if args.quick else 12
    t0 = time.perf_counter()
    rows = []
    for detector in ('contact', 'kinematic'):
        for noise in (False, True):
            for m in masses:
                for p in periods:
                    rows.append(one(detector, p, m, noise, cycles, seed=int(p * 100 + m)))
                    r = rows[-1]
                    print(f"{detector:9s} noise={str(noise):5s} {m:4.0f} kg {p:.1f} s: latency "
                          f"{r['latency_ms_mean'] or float('nan'):6.1f} ms (max "
                          f"{r['latency_ms_max'] or float('nan'):6.1f}), stamp error "
                          f"{r['stamp_error_ms_mean'] or float('nan'):6.1f} ms, missed "
                          f"{r['missed']}, extra {r['extra']}, phase error rms "
                          f"{r['phase_error_pct_rms']:.2f} % max {r['phase_error_pct_max']:.2f} %")
    out = REPO / 'benchmarks' / 'results'
    out.mkdir(parents=True, exist_ok=True)
    doc = {'benchmark': 'gait_phase', 'wall_s': time.perf_counter() - t0,
           'load_average': os.getloadavg(), 'cycles_per_case': cycles,
           'stride_variability': 0.03, 'hop_s': HOP_S, 'rows': rows}
    (out / 'gait_phase.json').write_text(json.dumps(doc, indent=1) + '\n')
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for detector, ls in (('contact', '-'), ('kinematic', '--')):
        for noise, marker in ((False, 'o'), (True, 'x')):
            for m, color in zip(masses, ('C0', 'C1', 'C2'), strict=False):
                sel = [r for r in rows if r['detector'] == detector and r['noise'] == noise
                       and r['mass_kg'] == m]
                x = [r['cycle_period_s'] for r in sel]
                label = f'{detector}, {m:.0f} kg{", noise" if noise else ""}'
                axes[0].plot(x, [r['latency_ms_mean'] or math.nan for r in sel], ls,
                             marker=marker, color=color, label=label)
                axes[1].plot(x, [r['phase_error_pct_rms'] for r in sel], ls, marker=marker,
                             color=color, label=label)
    axes[0].set_xlabel('cycle time (s)')
    axes[0].set_ylabel('heel-strike detection latency (ms)')
    axes[1].set_xlabel('cycle time (s)')
    axes[1].set_ylabel('reference phase error, rms (% of cycle)')
    axes[1].legend(fontsize=6, ncol=2)
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / 'gait_phase.png', dpi=110)
    print(f'wrote {out / "gait_phase.json"} and {out / "gait_phase.png"} '
          f'({doc["wall_s"]:.1f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
