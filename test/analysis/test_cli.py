"""csea-analyze: the summary of a recorded run equals csea-sim's, the other subcommands, and every
kind of bad input (clear message, non-zero exit, never a traceback)."""
from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from csea_ros.analysis import report
from csea_ros.analysis.bag import read_run
from csea_ros.analysis.synthetic import write_run_mcap
from csea_ros.cli import analyze as cli
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate, summarise
from csea_ros.recording.mcap_recorder import McapRecorder


def _no_traceback(proc) -> None:
    assert 'Traceback' not in proc.stderr and 'Traceback' not in proc.stdout


def _same(a, b, path: str = '') -> None:
    """Recursive equality of two summaries (floats to 1e-12 relative)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _same(a[k], b[k], f'{path}.{k}')
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f'{path}[{i}]')
    elif isinstance(a, float) and isinstance(b, float):
        assert b == pytest.approx(a, rel=1e-12, abs=1e-12), path
    else:
        assert a == b, path


@pytest.mark.parametrize('which', ['sine', 'gait_fsm'])
def test_summary_has_the_keys_and_values_of_csea_sim(which, request, tmp_path) -> None:
    log = request.getfixturevalue(f'{which}_log')
    mcap = request.getfixturevalue(f'{which}_mcap')
    out = tmp_path / 's.json'
    assert cli.main(['summary', str(mcap), '--json', str(out), '--plot',
                     str(tmp_path / 'p.png')]) == 0
    got = json.loads(out.read_text())
    rec = got.pop('recording')
    assert rec['complete'] and not rec['truncated'] and rec['message_counts']
    expected = json.loads(json.dumps(summarise(log)))
    _same(expected, got)
    assert got['cycles'] >= 2  # first and last excluded (section 7.6)
    assert (tmp_path / 'p.png').stat().st_size > 10_000


def test_summary_segmented_by_detected_gait_cycles(gait_fsm_mcap, tmp_path) -> None:
    out = tmp_path / 'g.json'
    assert cli.main(['summary', str(gait_fsm_mcap), '--cycles', 'gait_phase', '--json',
                     str(out)]) == 0
    s = json.loads(out.read_text())
    assert s['recording']['cycles_from'] == 'gait_phase'
    assert s['cycles'] >= 1
    assert s['cycle_period_s'] == pytest.approx(2.0, rel=0.01)


def test_compare_table_json_and_csv(sine_mcap, gait_fsm_mcap, tmp_path, capsys) -> None:
    js, cs = tmp_path / 'c.json', tmp_path / 'c.csv'
    code = cli.main(['compare', str(sine_mcap), str(gait_fsm_mcap), '--json', str(js),
                     '--csv', str(cs)])
    assert code == 0
    text = capsys.readouterr().out
    assert 'Table 7.3' in text and 'sine' in text and 'gait_fsm' in text
    rows = json.loads(js.read_text())
    assert [r['run'] for r in rows] == ['sine', 'gait_fsm']
    for r in rows:
        assert r['cycles'] >= 2
        assert r['actuator_error_max_deg_mean'] > 0 and r['actuator_error_max_deg_std'] >= 0
        assert r['actuator_error_max_deg_mean'] <= r['actuator_error_max_deg_run'] + 1e-12
        assert r['electrical_energy_j_mean'] > 0
    with cs.open() as fh:
        assert len(list(csv.DictReader(fh))) == 2
    # one bad run among good ones: the others are still compared, exit 3
    code = cli.main(['compare', str(sine_mcap), str(tmp_path / 'missing.mcap')])
    assert code == 3
    assert 'no such file' in capsys.readouterr().out


def test_compare_labels_runs_by_directory_and_scenario(sine_mcap, gait_fsm_mcap, tmp_path,
                                                      capsys) -> None:
    # csea-run names every recording run.mcap: the directory is what tells the runs apart
    paths = []
    for sub, src in (('A', sine_mcap), ('B', gait_fsm_mcap), ('C/x', sine_mcap),
                     ('D/x', sine_mcap)):
        (tmp_path / sub).mkdir(parents=True)
        paths.append(tmp_path / sub / 'run.mcap')
        shutil.copyfile(src, paths[-1])
    js = tmp_path / 'c.json'
    assert cli.main(['compare', *map(str, paths), '--json', str(js)]) == 0
    rows = json.loads(js.read_text())
    assert [r['run'] for r in rows] == ['A', 'B', 'C/x', 'D/x']
    assert [r['scenario'] for r in rows] == ['bench_sine', 'bench_gait_fsm', 'bench_sine',
                                             'bench_sine']
    assert [r['path'] for r in rows] == [str(p) for p in paths]
    table = capsys.readouterr().out.splitlines()
    body = [line.split() for line in table[3:7]]
    assert [(b[0], b[1]) for b in body] == [('A', 'bench_sine'), ('B', 'bench_gait_fsm'),
                                            ('C/x', 'bench_sine'), ('D/x', 'bench_sine')]


def test_run_labels_grow_until_unique() -> None:
    assert report.run_labels(['a/run.mcap', 'b/run.mcap']) == ['a', 'b']
    assert report.run_labels(['r/a/x/run.mcap', 'r/b/x/run.mcap', 'y.mcap']) == [
        'a/x', 'b/x', 'y']
    assert report.run_labels(['s/one.mcap', 't/two.mcap']) == ['one', 'two']
    assert report.run_labels(['same.mcap', 'same.mcap']) == ['same', 'same']


def test_plot_writes_every_figure(gait_fsm_mcap, tmp_path) -> None:
    assert cli.main(['plot', str(gait_fsm_mcap), '--out', str(tmp_path / 'plots')]) == 0
    names = sorted(p.name for p in (tmp_path / 'plots').glob('*.png'))
    assert names == ['cycles.png', 'figure_6_5.png', 'fsm.png', 'gait_cycle.png',
                     'torque_angle.png', 'torque_angle_cycles.png']
    assert all(p.stat().st_size > 5000 for p in (tmp_path / 'plots').glob('*.png'))


def test_csv_export_of_a_topic(sine_mcap, sine_log, tmp_path) -> None:
    out = tmp_path / 'js.csv'
    assert cli.main(['csv', str(sine_mcap), '--topic', 'joint_states', '--fields',
                     'position[1]', 'effort[1]', '--out', str(out)]) == 0
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ['log_time_ns', 'position[1]', 'effort[1]']
    assert len(rows) == len(sine_log) + 1
    got = np.array([float(r[1]) for r in rows[1:]])
    assert np.allclose(got, sine_log['actuator_angle_measured'], rtol=1e-11, atol=1e-15)
    out = tmp_path / 'all.csv'
    assert cli.main(['csv', str(sine_mcap), '--topic', 'gait_phase', '--out', str(out)]) == 0
    head = out.read_text().splitlines()[0].split(',')
    assert 'phase' in head and 'detector' in head and 'header.stamp.sec' in head
    assert cli.main(['csv', str(sine_mcap), '--topic', 'nope', '--out', str(out)]) == 2
    assert cli.main(['csv', str(sine_mcap), '--topic', 'imu', '--fields', 'bogus',
                     '--out', str(out)]) == 2


# -- robustness ---------------------------------------------------------------------------------
def _truncate(src: Path, dst: Path, fraction: float) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[:int(len(data) * fraction)])
    return dst


def test_truncated_run_gives_partial_results(sine_mcap, tmp_path) -> None:
    cut = _truncate(sine_mcap, tmp_path / 'cut.mcap', 0.6)
    out = tmp_path / 's.json'
    proc = run_cli('summary', str(cut), '--json', str(out))
    _no_traceback(proc)
    assert proc.returncode == 3, proc.stderr
    assert 'truncated' in proc.stderr or 'cut off' in proc.stderr
    s = json.loads(out.read_text())
    assert s['recording']['truncated'] and not s['stable']  # did not run its length
    assert 0 < s['samples'] < 6000 and s['cycles'] >= 1


def test_corrupted_chunk_is_skipped_and_reported(sine_mcap, tmp_path) -> None:
    data = bytearray(sine_mcap.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 200] = b'\xff' * 200
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    proc = run_cli('summary', str(bad))
    _no_traceback(proc)
    assert proc.returncode in (2, 3), proc.stderr
    assert 'csea-analyze:' in proc.stderr


def test_not_an_mcap_file_and_no_file(tmp_path) -> None:
    junk = tmp_path / 'junk.mcap'
    junk.write_text('hello, not a recording\n' * 10)
    for target in (junk, tmp_path / 'none.mcap', tmp_path):
        proc = run_cli('summary', str(target))
        _no_traceback(proc)
        assert proc.returncode == 2
        assert proc.stderr.startswith('csea-analyze: ')
    assert cli.main(['summary']) == 2  # usage error from argparse, no exception


def test_empty_run(tmp_path) -> None:
    path = tmp_path / 'empty.mcap'
    with McapRecorder(path, {'scenario': 'bench_sine'}) as rec:
        rec.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    proc = run_cli('summary', str(path))
    _no_traceback(proc)
    assert proc.returncode == 2 and 'no messages' in proc.stderr


def test_missing_topics_are_named(sine_log, tmp_path, capsys) -> None:
    path = write_run_mcap(sine_log, tmp_path / 'few.mcap', topics=['joint_states', 'imu'])
    assert cli.main(['summary', str(path)]) == 2
    err = capsys.readouterr().err
    assert 'missing topic(s): actuator_command' in err and 'controller_state' in err
    assert '/joint_states' in err  # what is there
    # what can be done is still done: the export of a recorded topic
    assert cli.main(['csv', str(path), '--topic', 'imu', '--out', str(tmp_path / 'i.csv')]) == 0


def test_run_without_scenario_metadata_needs_scenario(sine_log, tmp_path, capsys) -> None:
    path = write_run_mcap(sine_log, tmp_path / 'nometa.mcap', metadata={'document': ''})
    assert cli.main(['summary', str(path)]) == 2
    assert '--scenario' in capsys.readouterr().err
    assert cli.main(['summary', str(path), '--scenario', 'bench_sine', '--set',
                     'reference.frequency_hz=1.0', '--set', 'cycles=6']) == 0
    assert cli.main(['summary', str(path), '--scenario', 'no_such_scenario']) == 2


def test_run_without_a_complete_cycle(tmp_path) -> None:
    log = simulate(load_scenario('bench_sine', [('reference.frequency_hz', 0.2),
                                                ('cycles', 0.5)]))
    path = write_run_mcap(log, tmp_path / 'short.mcap')
    out = tmp_path / 's.json'
    proc = run_cli('summary', str(path), '--json', str(out))
    _no_traceback(proc)
    assert proc.returncode == 3
    assert 'no complete cycle' in proc.stderr
    s = json.loads(out.read_text())
    assert s['cycles'] == 0 and s['energy_per_cycle_j']['electrical'] is None
    assert s['actuator_error_max_deg']['all'] > 0  # figures over the whole run


def test_internal_errors_have_no_traceback(sine_mcap, monkeypatch, capsys) -> None:
    from csea_ros.analysis import report

    def boom(*_a, **_k):
        raise RuntimeError('kaput')
    monkeypatch.setattr(report, 'summarise_run', boom)
    assert cli.main(['summary', str(sine_mcap)]) == 4
    err = capsys.readouterr().err
    assert 'internal error: RuntimeError: kaput' in err and 'Traceback' not in err


def test_reader_sees_the_synthetic_file_like_a_recorded_one(sine_mcap) -> None:
    run = read_run(sine_mcap)
    assert run.complete and not run.truncated
    assert set(t.lstrip('/') for t in run.topics) >= {'joint_states', 'reference', 'gait_phase',
                                                      'actuator_command', 'controller_state'}
    assert run.joint_names() == ['knee', 'actuator']
    assert json.loads(run.metadata['document'])['name'] == 'bench_sine'


@pytest.mark.parametrize('quiet', [False, True])
@pytest.mark.parametrize('workers', [1, 2])
def test_streamed_summary_equals_the_whole_file_one(gait_fsm_mcap, workers, quiet, tmp_path,
                                                    capsys) -> None:
    whole, streamed = tmp_path / 'w.json', tmp_path / 's.json'
    assert cli.main(['summary', str(gait_fsm_mcap), '--read', 'whole', '--json',
                     str(whole)]) == 0
    capsys.readouterr()
    assert cli.main(['summary', str(gait_fsm_mcap), '--read', 'stream', '--workers',
                     str(workers), '--json', str(streamed), *(['--quiet'] if quiet else [])]) == 0
    # progress: streamed with progress, the file is read in four parts per worker
    err = [e for e in capsys.readouterr().err.splitlines() if 'reading gait_fsm.mcap' in e]
    parts = 4 * workers
    assert [e.split(' done')[0] for e in err] == ([] if quiet else [
        f'csea-analyze: reading gait_fsm.mcap {k}/{parts}' for k in range(1, parts + 1)])
    a, b = json.loads(whole.read_text()), json.loads(streamed.read_text())
    ra, rb = a.pop('recording'), b.pop('recording')
    assert (ra['read'], rb['read']) == ('whole', 'stream')
    assert ra['message_counts'] == rb['message_counts']
    _same(a, b)


def test_streamed_window_columns_are_bit_identical(sine_mcap, sine_log) -> None:
    from csea_ros.analysis import report, stream
    cols, run, sc = stream.stream_columns(sine_mcap, report.scenario_of, window_s=0.7,
                                          overlap_s=0.1, workers=0)
    loaded = report.open_run(sine_mcap)
    _s, log = report.summarise_run(loaded, report.scenario_of(loaded.run))
    for k, v in log.columns.items():
        assert np.array_equal(v, cols[k], equal_nan=True), k


def test_streamed_truncated_run_is_partial(gait_fsm_mcap, tmp_path) -> None:
    cut = _truncate(gait_fsm_mcap, tmp_path / 'cut.mcap', 0.5)
    out = tmp_path / 's.json'
    proc = run_cli('summary', str(cut), '--read', 'stream', '--json', str(out))
    _no_traceback(proc)
    assert proc.returncode == 3, proc.stderr
    s = json.loads(out.read_text())
    assert s['recording']['truncated'] and s['recording']['read'] == 'stream'
    assert 0 < s['samples'] < 8000


def test_synthetic_recording_follows_csea_run() -> None:
    """The test recordings use csea-run's topics and types and the plant's truth layout."""
    from csea_ros.analysis import synthetic
    from csea_ros.cli.run import RECORD_TOPICS
    for topic, type_name in synthetic.TOPICS.items():
        assert RECORD_TOPICS.get(topic) == type_name, topic
    pytest.importorskip('rclpy')
    from csea_ros.nodes.sim_plant_node import GROUND_TRUTH_FIELDS
    assert synthetic.GROUND_TRUTH_FIELDS == tuple(GROUND_TRUTH_FIELDS)
