"""The design report: ``report.md`` with the tables in the thesis's layout (our numbers beside the
thesis's), PNG figures, and ``design.json`` with every optimum."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .dynamics import PendulumLeg, amplitude_response
from .inertia import Drive, direct_drive_power, sea_power
from .locked import locked_power
from .objectives import LABELS, NAMES, UNITS
from .study import THESIS


def _f(v: Any, digits: int = 3) -> str:
    if v is None:
        return '—'
    if isinstance(v, str):
        return v
    v = float(v)
    if not math.isfinite(v):
        return str(v)
    if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
        return f'{v:.3g}'
    return f'{v:.{digits}g}'


def _edge(d: dict) -> str:
    if d.get('degenerate'):
        return 'constant on the grid (every point optimal)'
    return '; '.join(d.get('on_edge') or []) or '—'


def _plt() -> Any:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _figures(res: dict, out: Path) -> dict[str, str]:
    plt = _plt()
    arr = res['_arrays']
    files: dict[str, str] = {}
    # Figure 4.6-like: power over the cycle at the Table 4.4 optimum and the locked SEA (4.9).
    c = arr['cycle_mech']
    t44 = res['table_4_4']['E_gc']
    mech = Drive(electrical=False)
    elec = Drive(electrical=True)
    pct = 100 * c.t_s / (c.dt_s * c.t_s.size)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].plot(pct, c.torque[0] * c.knee[1], label='knee')
    ax[0].plot(pct, sea_power(c, np.array(t44['k_s_nm_per_rad']), np.array(t44['i_G']), mech),
               label=f"SEA k_s={t44['k_s_nm_per_rad']:g}, i_G={t44['i_G']:g} (Eq 4.9)")
    ax[0].plot(pct, direct_drive_power(c, np.array(t44['i_G']), mech), 'k--',
               label='DA (Eq 4.3)')
    ax[0].set(xlabel='gait cycle (%)', ylabel='mechanical power (W)',
              title='Table 4.4 optimum (cf. Figure 4.6)')
    ax[0].legend(fontsize=8)
    lc = arr['locked_cycle']
    lk = res['table_4_9']['locked']
    ul = res['table_4_9']['unlocked']
    ce = arr['cycle_el']
    pe = 100 * lc.t_s / (lc.dt_s * lc.t_s.size)
    ax[1].plot(pe, locked_power(lc, np.array(lk['i_G']), elec), 'r',
               label=f"locked k_s={lk['k_s_nm_per_rad']:g}, i_G={lk['i_G']:g}")
    ax[1].plot(pe, sea_power(ce, np.array(ul['k_s_nm_per_rad']), np.array(ul['i_G']), elec), 'm',
               label=f"unlocked k_s={ul['k_s_nm_per_rad']:g}, i_G={ul['i_G']:g}")
    ax[1].set(xlabel='gait cycle (%)', ylabel='supply power (W)',
              title='with efficiencies (cf. Figures 4.8, 4.9)')
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    files['power'] = 'power.png'
    fig.savefig(out / files['power'], dpi=110)
    plt.close(fig)
    # Table 4.4 / 4.8 grids of E_gc
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for a, key, title in ((ax[0], 'grids_4_4', 'E_gc mechanical (Eq 4.9), J'),
                          (ax[1], 'grids_4_8', 'E_gc with efficiencies (Eq 4.19), J')):
        grid = arr[key]['E_gc']
        im = a.imshow(np.log10(grid.T), origin='lower', aspect='auto',
                      extent=[arr['ks_grid'][0], arr['ks_grid'][-1], arr['g_grid'][0],
                              arr['g_grid'][-1]])
        i, j = np.unravel_index(int(np.argmin(grid)), grid.shape)
        a.plot(arr['ks_grid'][i], arr['g_grid'][j], 'w*', ms=12)
        a.set(xlabel='k_s (N m/rad)', ylabel='i_G', title=title)
        fig.colorbar(im, ax=a, label='log10 E_gc')
    fig.tight_layout()
    files['grids'] = 'grids.png'
    fig.savefig(out / files['grids'], dpi=110)
    plt.close(fig)
    # Figure 4.7
    leg = PendulumLeg(**res['dynamics']['leg'])
    f = np.geomspace(0.1, 100, 2000)
    fig, a = plt.subplots(figsize=(6, 4))
    for case in res['dynamics']['cases']:
        if case['k_s_nm_per_rad'] == res['config'].get('locked_k_s', 296.0):
            a.loglog(f, amplitude_response(leg, case['k_s_nm_per_rad'], case['I_a_kg_m2'], f),
                     label=f"i_G={case['i_G']:g}")
    a.axvline(res['dynamics']['gait_base_frequency_hz'], color='grey', ls=':')
    a.set(xlabel='frequency (Hz)', ylabel='|theta_a / tau_a| (rad/N m)',
          title='Eq 4.11 (cf. Figure 4.7)')
    a.legend(fontsize=8)
    fig.tight_layout()
    files['dynamics'] = 'dynamics.png'
    fig.savefig(out / files['dynamics'], dpi=110)
    plt.close(fig)
    if 'maps' in res:
        m = res['maps']
        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        for a, key, title in ((ax[0], 'k_s_opt_nm_per_rad', 'optimal k_s (N m/rad), Figure 4.10'),
                              (ax[1], 'i_G_locked_opt', 'optimal i_G locked, Figure 4.11')):
            im = a.imshow(np.asarray(m[key]), origin='lower', aspect='auto',
                          extent=[m['cycle_periods_s'][0], m['cycle_periods_s'][-1],
                                  m['masses_kg'][0], m['masses_kg'][-1]])
            a.set(xlabel='t_gc (s)', ylabel='m_h (kg)', title=title)
            fig.colorbar(im, ax=a)
        fig.tight_layout()
        files['maps'] = 'maps.png'
        fig.savefig(out / files['maps'], dpi=110)
        plt.close(fig)
    return files


def _md(res: dict, files: dict[str, str]) -> str:
    th = THESIS
    cfg = res['config']
    L: list[str] = []
    L.append(f"# Actuator design study (chapter 4) for gait `{res['gait']['name']}`\n")
    L.append(f"Gait: {res['gait']['source']}. Subject {cfg['subject_mass_kg']:g} kg, "
             f"t_gc {cfg['cycle_period_s']:g} s, motor {cfg['motor']}. The thesis's numbers "
             'come from its own gait data (Winter\'s, scaled to 75 kg and 1.3 s); where ours '
             'differ, the main reason is the other gait data (the shipped Fukuchi 2018 mean has '
             'a lower stance flexor peak and a smaller range of motion, Table 4.1) or, where '
             'noted, the thesis\'s numerical derivatives.\n')
    L.append(f"Computed in {res['timings_s']['total']:.1f} s.\n")
    t1 = res['table_4_1']
    L.append('## Table 4.1 — characteristics of the knee\n')
    L.append('| parameter | ours | thesis |\n| --- | --- | --- |')
    L.append(f"| max torque (N m/kg) | {_f(t1['torque_max_nm_per_kg'])} | 0.49 |")
    L.append(f"| range of motion (deg) | {_f(t1['range_of_motion_deg'][0])} to "
             f"{_f(t1['range_of_motion_deg'][1])} | 0 to 66.5 |")
    L.append(f"| max velocity (deg/s, at t_gc) | {_f(t1['velocity_max_deg_per_s'])} | 286.8 |")
    L.append(f"| peak power max / min (W/kg) | {_f(t1['power_max_w_per_kg'])} / "
             f"{_f(t1['power_min_w_per_kg'])} | 0.29 / -0.73 |")
    L.append(f"| net work per cycle (J/kg) | {_f(t1['net_work_j_per_kg'])} | — |\n")
    L.append('## Table 4.3 — without actuator inertia (Eq 4.4–4.7), per kg\n')
    L.append('Global optimum: for each k_s the objectives E_gc, E_gc,+ and P_max are convex in '
             '(k_p, k_p θ_a,0) on the thesis\'s bounds (k_p ≥ 0, |θ_a,0| ≤ 2π), solved exactly '
             'as a linear programme; k_s is searched on a log grid 0.01–10⁴ N m/kg/rad and '
             'refined. E_gc,rec is the same for every parameter set (springs are conservative '
             'over a periodic cycle); E_gc,- is unbounded below, so its value is that of the '
             'search box\'s edge — the thesis\'s huge values for both are artefacts of the '
             'same unboundedness and of its numerical derivatives.\n')
    L.append('| objective | value (ours) | k_s | k_p | θ_a,0 | edge | thesis value | thesis '
             'k_s, k_p, θ_a,0 |\n| --- | --- | --- | --- | --- | --- | --- | --- |')
    for n in NAMES:
        d = res['table_4_3']['spea'][n]
        t = th['table_4_3'][n]
        L.append(f"| {LABELS[n]} | {_f(d['value'])} | {_f(d['k_s_nm_per_kg_rad'])} | "
                 f"{_f(d['k_p_nm_per_kg_rad'])} | {_f(d['theta_a0_rad'])} | "
                 f"{'; '.join(d['on_edge']) or d['note'] or '—'} | {_f(t['value'])} | "
                 f"{_f(t['k_s'])}, {_f(t['k_p'])}, {_f(t['theta_a0'])} |")
    sea = res['table_4_3']['sea']['E_gc']
    L.append(f"\nSEA alone (k_p = 0): min E_gc = {_f(sea['value'])} J/kg at k_s = "
             f"{_f(sea['k_s_nm_per_kg_rad'])} N m/kg/rad (thesis 0.147 at 3.94); the knee itself "
             f"needs E_gc = {_f(res['table_4_3']['knee']['E_gc'])} J/kg.\n")
    for key, title, eq in (('table_4_4', 'Table 4.4 — with actuator inertia', 'Eq 4.9'),
                           ('table_4_8', 'Table 4.8 — with component efficiencies',
                            'Eq 4.13–4.19')):
        L.append(f'## {title} ({eq}), brute force over k_s {cfg["stiffness_grid_nm_per_rad"]} '
                 f'and i_G {cfg["gear_grid"]} (start, stop, step)\n')
        L.append('| objective | SEA / DA (ours) | k_s, i_G (ours) | on the grid edge | SEA / DA '
                 '(thesis) | k_s, i_G (thesis) |\n| --- | --- | --- | --- | --- | --- |')
        for n in NAMES:
            d = res[key][n]
            t = th[key][n]
            u = UNITS[n]
            L.append(f"| {LABELS[n]} | {_f(d['value'])} {u} / {_f(d['direct_drive_value'])} {u} | "
                     f"{_f(d['k_s_nm_per_rad'])}, {_f(d['i_G'])} | {_edge(d)} | "
                     f"{_f(t['value'])} / {_f(t['da'])} | {t['k_s']}, {t['i_G']} |")
        L.append('')
    L.append('Edges: E_gc,- is unbounded (its optimum always sits on k_s = 1 and the largest '
             'i_G: a softer spring and more inertia recuperate ever more); widening the grid '
             'only moves it. With the mechanical model E_gc,rec is constant (the knee\'s net '
             'work); the thesis\'s -89.85 J is a numerical-derivative artefact. Where E_gc or '
             'E_gc,+ of Table 4.4 sit on i_G = 1, the smallest reflected inertia wins: the '
             'optimum is then the no-inertia one (Table 4.3 × m_h) and a gear ratio below 1 is '
             'no reduction gear, so the bound stays.\n')
    t9 = res['table_4_9']
    lk, ul = t9['locked'], t9['unlocked']
    L.append('## Table 4.9 — locked in stance, with efficiencies\n')
    L.append('| system | E_gc (J) | E_gc,rec (J) | parameters | thesis E_gc / E_gc,rec |\n'
             '| --- | --- | --- | --- | --- |')
    L.append(f"| with locking | {_f(lk['objectives']['E_gc'])} | "
             f"{_f(lk['objectives']['E_gc_rec'])} | k_s = {_f(lk['k_s_nm_per_rad'])}, "
             f"i_G = {_f(lk['i_G'])} (min E_gc,rec) | 4.3 / -3.67 (296, 74) |")
    L.append(f"| with locking, brake included (section 5.4) | {_f(lk['with_brake']['E_gc'])} | "
             f"{_f(lk['with_brake']['E_gc_rec'])} | brake {_f(lk['brake_j'])} J | — / 0.23 |")
    lo = t9['locked_at_k_s_opt']
    L.append(f"| with locking at our k_s optimum | {_f(lo['objectives']['E_gc'])} | "
             f"{_f(lo['objectives']['E_gc_rec'])} | k_s = {_f(lo['k_s_nm_per_rad'])}, "
             f"i_G = {_f(lo['i_G'])} | — |")
    L.append(f"| without locking | {_f(ul['E_gc'])} | {_f(ul['E_gc_rec'])} | k_s = "
             f"{_f(ul['k_s_nm_per_rad'])}, i_G = {_f(ul['i_G'])} | 12.86 / 4.19 (168, 95) |")
    da = t9['da_at_unlocked_i_G']
    L.append(f"| DA | {_f(da['E_gc'])} | {_f(da['E_gc_rec'])} | i_G = {_f(da['i_G'])} | "
             '14.86 / 6.3 (95) |\n')
    L.append(f"Lock angle θ_a at 50 %: {_f(lk['lock_angle_rad'])} rad (thesis 0.12 rad).\n")
    dyn = res['dynamics']
    L.append('## Natural dynamics (Eq 4.10–4.12, Figure 4.7)\n')
    L.append('| k_s (N m/rad) | i_G | I_a (kg m²) | resonances (Hz) | antiresonance (Hz) |\n'
             '| --- | --- | --- | --- | --- |')
    for cs in dyn['cases']:
        L.append(f"| {_f(cs['k_s_nm_per_rad'])} | {_f(cs['i_G'])} | {_f(cs['I_a_kg_m2'])} | "
                 f"{_f(cs['resonances_hz'][0])}, {_f(cs['resonances_hz'][1])} | "
                 f"{_f(cs['antiresonance_hz'])} |")
    L.append(f"\nThesis: first resonance 0.744 Hz, antiresonance 3.82 Hz, second resonance 25 / "
             f"21.1 / 18.3 Hz for i_G = 26 / 31 / 36 (k_s = 296). Gait base frequency "
             f"{_f(dyn['gait_base_frequency_hz'])} Hz; Eq 4.12 k_o = "
             f"{_f(dyn['k_o_nm_per_rad'])} N m/rad (thesis 0.41).\n")
    L.append(f"![dynamics]({files['dynamics']})\n")
    if 'maps' in res:
        m = res['maps']
        L.append('## Subject mass and cycle time (Figures 4.10, 4.11)\n')
        L.append(f"Optimal k_s (min E_gc, Eq 4.9) over m_h {m['masses_kg'][0]:g}–"
                 f"{m['masses_kg'][-1]:g} kg and t_gc {m['cycle_periods_s'][0]:g}–"
                 f"{m['cycle_periods_s'][-1]:g} s: {_f(m['k_s_range'][0])}–"
                 f"{_f(m['k_s_range'][1])} N m/rad (thesis 234–354); share of the map on the "
                 f"k_s grid's edge {m['k_s_edges']}; the gear ratio of that optimum is on the "
                 f"grid's lower edge in {100 * m['i_G_of_k_s_edges']['at_minimum']:.0f} % of "
                 'the map (as in Table 4.4: least inertia is best). Optimal i_G of the locked '
                 'SEA (min E_gc,rec with efficiencies, at that k_s): '
                 f"{_f(m['i_G_locked_range'][0])}"
                 f"–{_f(m['i_G_locked_range'][1])} (thesis 53–166); on the edge: "
                 f"{m['i_G_locked_edges']}.\n")
        L.append(f"![maps]({files['maps']})\n")
    L.append('## Motor and gear alternatives (locked SEA, with efficiencies and brake)\n')
    L.append('| motor | gear | i_G | k_s | E_gc incl. brake (J) | E_gc,rec incl. brake (J) | '
             'DA E_gc / E_gc,rec (J) | peak motor torque (N m) |\n'
             '| --- | --- | --- | --- | --- | --- | --- | --- |')
    for r in res['catalogue']['rows']:
        mark = '' if r['motor_verified'] else ' (unverified data)'
        L.append(f"| {r['motor']}{mark} | {r['gear']} | {_f(r['i_G'])} | "
                 f"{_f(r['k_s_nm_per_rad'])} | {_f(r['locked']['with_brake']['E_gc'])} | "
                 f"{_f(r['locked']['with_brake']['E_gc_rec'])} | {_f(r['da_E_gc'])} / "
                 f"{_f(r['da_E_gc_rec'])} | {_f(r['torque_peak_motor_nm'])} |")
    L.append('\n## Figures\n')
    L.append(f"![power]({files['power']})\n\n![grids]({files['grids']})\n")
    L.append('Reference: F. Stuhlenmiller, "Design of an Elastic Actuation System for a '
             'Gait-Assistive Active Orthosis for Incomplete Spinal Cord Injured Subjects", Master '
             'thesis, TU Darmstadt, 2016, chapter 4 and section 5.4.\n')
    return '\n'.join(L)


def public(res: dict) -> dict:
    """``res`` without the arrays (the content of design.json)."""
    return {k: v for k, v in res.items() if not k.startswith('_')}


def write_report(res: dict, out: Path) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    res['config'].setdefault('locked_k_s', res['table_4_9']['locked']['k_s_nm_per_rad'])
    files = _figures(res, out)
    (out / 'report.md').write_text(_md(res, files), encoding='utf-8')
    (out / 'design.json').write_text(json.dumps(public(res), indent=1) + '\n', encoding='utf-8')
    return {'report': out / 'report.md', 'json': out / 'design.json',
            **{k: out / v for k, v in files.items()}}
