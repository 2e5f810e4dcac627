"""One self-contained HTML page per run (``csea-analyze report``) or for several runs side by side
(``csea-analyze compare --report``): the summary table with the JSON keys of csea-sim, every
figure of ``csea-analyze plot`` embedded as a data URI, the run's scenario and parameters, the
faults and diagnostics the run recorded and the warnings of the node logs that csea-run leaves
beside ``run.mcap``.  No network, no scripts from elsewhere: the page opens from a file.
"""
from __future__ import annotations

import base64
import html
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..model.scenario import Scenario
from ..model.simulation import RunLog
from .bag import Run, TopicNotFoundError
from .report import LoadedRun, plot_all

FIGURE_CAPTIONS = {
    'figure_6_5.png': 'The run over time in the layout of Figure 6.5 (grey: brake engaged)',
    'gait_cycle.png': 'Every analysed cycle over 0-100 %, mean ± SD, reference dashed, '
                      'FSM states shaded',
    'torque_angle_cycles.png': 'Torque-angle loop per cycle',
    'cycles.png': 'Maximum error and energy per cycle',
    'torque_angle.png': 'Spring torque over deflection with the k_s line; knee torque-angle',
    'fsm.png': 'FSM state, brake and detected gait phase',
}
FAULT_NAMES = {0: 'none', 1: 'stale state', 2: 'stale reference', 3: 'bad input', 4: 'estop',
               5: 'limit', 6: 'oscillation in stance'}  # ControllerState.msg FAULT_*
DIAG_LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
# rclpy's console format "[WARN] [1734...] [node]: text", Python warnings and tracebacks
LOG_PROBLEM = re.compile(r'\[(WARN|WARNING|ERROR|FATAL)\]|Traceback|\bWarning:|\bError:')
NODE_LOGS = ('sim_plant', 'hardware_bridge', 'reference', 'impedance_controller',
             'gait_phase', 'recorder', 'sim_devices')

STYLE = """
body { font-family: sans-serif; margin: 1.5em; color: #222; max-width: 1300px; }
h1 { font-size: 1.4em; } h2 { font-size: 1.15em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.85em; }
td, th { border: 1px solid #ccc; padding: 2px 6px; text-align: left; vertical-align: top; }
td.num { text-align: right; font-family: monospace; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
pre { background: #f6f6f6; padding: 0.5em; font-size: 0.8em; overflow-x: auto; }
.bad { color: #b00; font-weight: bold; } .ok { color: #070; }
.side { display: grid; gap: 1em; }
"""
# Counts the figures the browser decoded (the browser test reads it from the rendered DOM).
SCRIPT = """
window.addEventListener('load', function () {
  var imgs = document.querySelectorAll('img.figure');
  var ok = 0;
  imgs.forEach(function (i) { if (i.complete && i.naturalWidth > 0) { ok += 1; } });
  document.body.setAttribute('data-figures', String(imgs.length));
  document.body.setAttribute('data-figures-rendered', String(ok));
});
"""


@dataclass
class RunPage:
    """What a run's section is built from."""

    label: str
    loaded: LoadedRun
    scenario: Scenario
    summary: dict
    log: RunLog


def flatten(summary: Mapping[str, Any], prefix: str = '',
            skip: Sequence[str] = ('per_cycle', 'sweep', 'recording')) -> list[tuple[str, Any]]:
    """Dotted keys of a summary (``knee_error_max_deg.swing``) with their values."""
    out: list[tuple[str, Any]] = []
    for k, v in summary.items():
        key = f'{prefix}{k}'
        if not prefix and k in skip:
            continue
        if isinstance(v, Mapping):
            out += flatten(v, f'{key}.', skip)
        else:
            out.append((key, v))
    return out


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return f'<td class="{"ok" if v else "bad"}">{"yes" if v else "NO"}</td>'
    if isinstance(v, float):
        return f'<td class="num">{v:.6g}</td>'
    if isinstance(v, int):
        return f'<td class="num">{v}</td>'
    if v is None:
        return '<td class="num">-</td>'
    return f'<td>{html.escape(str(v))}</td>'


def faults(run: Run) -> list[dict[str, Any]]:
    """Each controller fault as it became active: time from the first state (s), code, name,
    reason."""
    try:
        t_ns, code = run.series('controller_state', 'fault_code')
    except TopicNotFoundError:
        return []
    code = np.asarray(code, dtype=np.int64)
    if code.size == 0:
        return []
    rises = np.flatnonzero((code != 0) & (np.concatenate([[0], code[:-1]]) != code))
    if rises.size == 0:
        return []
    try:
        reasons = run.series('controller_state', 'fault_reason')[1]
    except Exception:  # noqa: BLE001 - a reason is a nicety; the code is what counts
        reasons = None
    return [{'t_s': float((t_ns[i] - t_ns[0]) * 1e-9), 'code': int(code[i]),
             'name': FAULT_NAMES.get(int(code[i]), 'unknown'),
             'reason': str(reasons[i]) if reasons is not None else ''} for i in rises[:200]]


def diagnostics(run: Run) -> list[dict[str, Any]]:
    """Every non-OK ``/diagnostics`` status, grouped by name, level and message."""
    try:
        run.resolve_topic('/diagnostics')
    except TopicNotFoundError:
        return []
    groups: dict[tuple[str, int, str], dict[str, Any]] = {}
    t0 = None
    for t_ns, msg in run.messages('/diagnostics'):
        t0 = t_ns if t0 is None else t0
        for st in msg.status:
            level = int.from_bytes(st.level, 'little') if isinstance(st.level, bytes) \
                else int(st.level)
            if level == 0:
                continue
            key = (st.name, level, st.message)
            g = groups.setdefault(key, {'name': st.name, 'level': DIAG_LEVELS.get(level, level),
                                        'message': st.message, 'count': 0,
                                        'first_s': (t_ns - t0) * 1e-9})
            g['count'] += 1
    return list(groups.values())


def log_problems(run_dir: Path, limit: int = 50) -> dict[str, list[str]]:
    """Warning and error lines of the node logs csea-run writes into the run directory."""
    out: dict[str, list[str]] = {}
    for name in NODE_LOGS:
        p = run_dir / f'{name}.log'
        if not p.is_file():
            continue
        lines = [ln for ln in p.read_text(encoding='utf-8', errors='replace').splitlines()
                 if LOG_PROBLEM.search(ln)]
        out[name] = lines[:limit] + ([f'... {len(lines) - limit} more'] if len(lines) > limit
                                     else [])
    return out


def graph_run(run_dir: Path) -> list[tuple[str, Any]]:
    """What csea-run's summary.json beside the recording says about the run itself (mode, wall
    time, real-time factor, pauses, plant-time figures), dotted keys; [] without one."""
    p = run_dir / 'summary.json'
    try:
        s = json.loads(p.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return []
    if not isinstance(s, dict) or not isinstance(s.get('graph'), dict):
        return []
    g = s['graph']
    rows: list[tuple[str, Any]] = [(k, s.get(k)) for k in ('wall_time_s', 'real_time_factor')]
    rows += [(f'graph.{k}', g.get(k)) for k in ('mode', 'plant', 'complete')]
    rows.append(('graph.pauses', len(g.get('pauses') or [])))
    for k, v in flatten(s.get('plant_time') or {}, 'plant_time.'):
        rows.append((k, v if not isinstance(v, list) else ', '.join(map(str, v))))
    return rows


def _img(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode('ascii')
    return (f'<figure><img class="figure" alt="{html.escape(path.name)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{html.escape(caption)}'
            '</figcaption></figure>')


def _table(rows: list[tuple[str, Any]], head: tuple[str, str] = ('key', 'value')) -> str:
    body = ''.join(f'<tr><td><code>{html.escape(k)}</code></td>{_cell(v)}</tr>'
                   for k, v in rows)
    return f'<table><tr><th>{head[0]}</th><th>{head[1]}</th></tr>{body}</table>'


def _run_section(page: RunPage, fig_dir: Path, level: int = 2) -> str:
    h = f'h{level}'
    run = page.loaded.run
    parts = [f'<{h}>Summary</{h}>', _table(flatten(page.summary))]
    pcs = page.summary.get('per_cycle') or []
    if pcs:
        parts.append(f'<{h}>Per cycle</{h}><table><tr><th>cycle</th><th>start (s)</th>'
                     '<th>knee error max (deg)</th><th>actuator error max (deg)</th>'
                     '<th>electrical energy (J)</th></tr>' + ''.join(
                         f'<tr>{_cell(c["cycle"])}{_cell(c["start_s"])}'
                         f'{_cell(c["knee_error_max_deg"]["all"])}'
                         f'{_cell(c["actuator_error_max_deg"]["all"])}'
                         f'{_cell(c["energy_j"]["electrical"])}</tr>' for c in pcs)
                     + '</table>')
    parts.append(f'<{h}>Figures</{h}>')
    for p in plot_all(page.loaded, page.scenario, page.summary, page.log, fig_dir):
        parts.append(_img(p, FIGURE_CAPTIONS.get(p.name, p.stem)))
    fl = faults(run)
    dg = diagnostics(run)
    parts.append(f'<{h}>Faults and diagnostics</{h}>')
    if fl:
        parts.append('<table><tr><th>t (s)</th><th>code</th><th>fault</th><th>reason</th></tr>'
                     + ''.join(f'<tr>{_cell(f["t_s"])}{_cell(f["code"])}{_cell(f["name"])}'
                               f'{_cell(f["reason"])}</tr>' for f in fl) + '</table>')
    else:
        parts.append('<p class="ok">No controller fault recorded.</p>')
    if dg:
        parts.append('<table><tr><th>name</th><th>level</th><th>message</th><th>count</th>'
                     '<th>first (s)</th></tr>' + ''.join(
                         f'<tr>{_cell(d["name"])}{_cell(d["level"])}{_cell(d["message"])}'
                         f'{_cell(d["count"])}{_cell(d["first_s"])}</tr>' for d in dg)
                     + '</table>')
    else:
        parts.append('<p>No /diagnostics status other than OK'
                     f'{"" if "/diagnostics" in run.topics else " (not recorded)"}.</p>')
    graph = graph_run(page.loaded.path.parent)
    if graph:
        parts.append(f'<{h}>The graph run (csea-run)</{h}>' + _table(graph))
    logs = log_problems(page.loaded.path.parent)
    parts.append(f'<{h}>Node log warnings</{h}>')
    if not logs:
        parts.append('<p>No node logs beside the recording.</p>')
    for name, lines in logs.items():
        text = '\n'.join(lines) if lines else '(none)'
        parts.append(f'<p><b>{html.escape(name)}.log</b></p><pre class="log">'
                     f'{html.escape(text)}</pre>')
    rec = page.summary.get('recording', {})
    parts.append(f'<{h}>Recording</{h}>' + _table(
        [('path', str(page.loaded.path)), ('complete', rec.get('complete')),
         ('truncated', rec.get('truncated')),
         ('problems', '; '.join(rec.get('problems') or []) or None)] +
        [(f'messages {t}', n) for t, n in sorted((rec.get('message_counts') or {}).items())]))
    doc = page.scenario.document or {}
    scen = {k: v for k, v in doc.items() if k != 'params'}
    parts.append(f'<{h}>Scenario</{h}><pre>{html.escape(json.dumps(scen, indent=2, default=str))}'
                 '</pre>')
    parts.append(f'<{h}>Parameters</{h}><pre>'
                 f'{html.escape(json.dumps(doc.get("params", {}), indent=2, default=str))}</pre>')
    return '\n'.join(parts)


def _page(title: str, body: str) -> str:
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<title>{html.escape(title)}</title><style>{STYLE}</style>'
            f'<script>{SCRIPT}</script></head><body>\n<h1>{html.escape(title)}</h1>\n{body}\n'
            '</body></html>\n')


def write_run_report(page: RunPage, out_dir: Path) -> Path:
    """``out_dir/report.html`` (figures also as PNG in ``out_dir/figures``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    body = _run_section(page, out_dir / 'figures')
    out = out_dir / 'report.html'
    stable = page.summary.get('stable')
    title = f'{page.label}: {page.scenario.name} ({"stable" if stable else "NOT stable"})'
    out.write_text(_page(title, body), encoding='utf-8')
    return out


def write_compare_report(pages: Sequence[RunPage], rows: list[dict[str, Any]],
                         out_dir: Path) -> Path:
    """``out_dir/report.html``: the compare table, then the runs side by side (one column
    each)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    table = ('<table><tr>' + ''.join(f'<th>{html.escape(k)}</th>' for k in keys) + '</tr>'
             + ''.join('<tr>' + ''.join(_cell(r.get(k)) for k in keys) + '</tr>' for r in rows)
             + '</table>')
    cols = []
    for i, page in enumerate(pages):
        cols.append(f'<div><h2>{html.escape(page.label)} ({html.escape(page.scenario.name)})'
                    f'</h2>{_run_section(page, out_dir / "figures" / f"{i}", level=3)}</div>')
    grid = (f'<div class="side" style="grid-template-columns: repeat({max(1, len(pages))}, '
            f'minmax(0, 1fr))">{"".join(cols)}</div>')
    body = ('<h2>Table 7.3 layout: mean and standard deviation over the analysed cycles</h2>'
            + table + grid)
    out = out_dir / 'report.html'
    out.write_text(_page(f'compare: {", ".join(p.label for p in pages)}', body),
                   encoding='utf-8')
    return out


__all__ = ['RunPage', 'diagnostics', 'faults', 'flatten', 'graph_run', 'log_problems',
           'write_compare_report', 'write_run_report']
