"""Gait-cycle figures: csea-sim runs' columns over 0-100 % of the cycle (bench sine and the bench
gait with FSM and brake), checked against what the run is known to be."""
from __future__ import annotations

import numpy as np
import pytest

from csea_ros.analysis import gait_cycle as gc
from csea_ros.model.simulation import RunLog, summarise


def _cycles(log: RunLog) -> list[int]:
    return gc.analysed_cycles(summarise(log))


def test_sine_periods_overlay_on_the_reference(sine_log: RunLog) -> None:
    cycles = _cycles(sine_log)
    assert cycles == [1, 2, 3, 4]  # 6 periods, first and last excluded (section 7.6)
    d = gc.derived_columns(sine_log.columns, sine_log.scenario.params)
    cs = gc.normalise_cycles(sine_log.columns, cycles, d)
    assert cs.percent[0] == 0.0 and cs.percent[-1] == 100.0 and cs.percent.size == 101
    ref_mean, ref_std = cs.mean_std('knee_angle_d_deg')
    # the same sine every period: 10 deg amplitude, sin(2 pi p), no spread between periods
    expected = 10.0 * np.sin(2 * np.pi * cs.percent / 100.0)
    assert np.max(np.abs(ref_mean - expected)) < 0.05
    assert np.max(ref_std) < 1e-6
    # the pendulum tracks it within the run's own maximum error
    err_max = summarise(sine_log)['knee_error_max_deg']['all']
    assert np.max(np.abs(cs.values['knee_error_deg'])) <= err_max + 1e-9
    mean, _ = cs.mean_std('knee_angle_deg')
    assert np.max(np.abs(mean - ref_mean)) <= err_max + 1e-9


def test_gait_cycle_fsm_states_match_the_time_fractions(gait_fsm_log: RunLog) -> None:
    summary = summarise(gait_fsm_log)
    cycles = gc.analysed_cycles(summary)
    assert len(cycles) == summary['cycles'] >= 2
    cs = gc.normalise_cycles(gait_fsm_log.columns, cycles, {
        't': gait_fsm_log.columns['t_s']})
    mode = cs.fsm_mode()
    assert set(np.unique(mode)) == {1, 2, 3}
    # the share of the cycle in each state (percent axis) is the run's time fraction
    for state, frac in summary['fsm_time_fraction'].items():
        assert np.mean(mode[:-1] == int(state)) == pytest.approx(frac, abs=0.03)
    # time runs through a cycle linearly: 0 % is the cycle's start, 100 % one period later
    period = gait_fsm_log.scenario.reference.cycle_period_s
    for j, c in enumerate(cycles):
        start = summary['per_cycle'][j]['start_s']
        assert cs.values['t'][j] == pytest.approx(start + period * cs.percent / 100.0, abs=1e-9)
        assert c == summary['per_cycle'][j]['cycle']


def test_a_cycle_without_samples_is_refused(sine_log: RunLog) -> None:
    with pytest.raises(ValueError, match='cycle 99'):
        gc.normalise_cycles(sine_log.columns, [99], {'t': sine_log.columns['t_s']})


@pytest.mark.parametrize('which', ['sine', 'gait_fsm'])
def test_figures_are_written(which: str, request: pytest.FixtureRequest, tmp_path) -> None:
    log: RunLog = request.getfixturevalue(f'{which}_log')
    cycles = _cycles(log)
    unit = gc.cycle_unit(log.scenario.reference.trajectory)
    p = gc.plot_gait_cycles(log.columns, log.scenario.params, cycles, tmp_path / 'g.png',
                            title=log.scenario.name, unit=unit)
    q = gc.plot_torque_angle_cycles(log.columns, log.scenario.params, cycles,
                                    tmp_path / 'ta.png')
    assert p.stat().st_size > 30_000 and q.stat().st_size > 20_000
    empty = gc.plot_gait_cycles(log.columns, log.scenario.params, [], tmp_path / 'e.png')
    assert empty.stat().st_size > 1000


def test_cycle_counts_have_integer_ticks(gait_fsm_log: RunLog) -> None:
    import matplotlib.pyplot as plt

    from csea_ros.analysis.report import cycles_figure
    fig = cycles_figure(summarise(gait_fsm_log))  # cycles 1 and 2: matplotlib would put 1.25
    try:
        fig.canvas.draw()
        ticks = fig.axes[1].get_xticks()
        shown = [t for t in ticks if fig.axes[1].get_xlim()[0] <= t <= fig.axes[1].get_xlim()[1]]
        assert shown and all(float(t).is_integer() for t in shown), ticks
    finally:
        plt.close(fig)
