"""The Foxglove and PlotJuggler layouts in config/layouts name only topics of the topic table and
only fields that a recording of csea-run has."""
from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from csea_ros.analysis.bag import Run, read_run
from csea_ros.recording.topics import RUN_TOPICS, TOPIC_TYPES

LAYOUTS = Path(__file__).resolve().parents[2] / 'config' / 'layouts'
TOPICS = {'/' + t.lstrip('/') for t in TOPIC_TYPES}
# What each layout must show (the issue: tracking, torques, FSM and brake, diagnostics).
MUST_SHOW = ('/joint_states', '/reference', '/actuator_command', '/controller_state')


def foxglove_paths() -> list[tuple[str, str]]:
    """(topic, field path) of every message path in the Foxglove layout; field '' for panels
    that take a whole topic."""
    doc = json.loads((LAYOUTS / 'foxglove_knee.json').read_text())
    out = []
    for panel_id, cfg in doc['configById'].items():
        for p in cfg.get('paths', []):
            topic, _, field = p['value'].partition('.')
            out.append((topic, field))
        for key in ('topicToRender', 'topicPath'):
            if key in cfg:
                out.append((cfg[key], ''))
        assert panel_id.split('!')[0] in {'Plot', 'StateTransitions', 'DiagnosticSummary',
                                           'RawMessages'}
    return out


def _panels_in_tree(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels_in_tree(node['first']) + _panels_in_tree(node['second'])


def plotjuggler_curves() -> list[str]:
    root = ET.parse(LAYOUTS / 'plotjuggler_knee.xml').getroot()
    return [c.get('name') for c in root.iter('curve')]


def _plotjuggler_field(run: Run, name: str) -> None:
    """Resolve a PlotJuggler series name on a recording: JointState as PlotJuggler's ROS parser
    names it (/joint_states/<joint>/<field>), every other message /topic/field/subfield."""
    for topic in sorted(TOPICS, key=len, reverse=True):
        if name.startswith(topic + '/'):
            rest = name[len(topic) + 1:]
            if run.topics.get(topic) == 'sensor_msgs/msg/JointState':
                joint, field = rest.split('/')
                assert run.joint(joint, field)[1].size > 0, name
            else:
                assert run.series(topic, rest.replace('/', '.'))[1].size > 0, name
            return
    raise AssertionError(f'{name}: no topic of the topic table')


@pytest.fixture(scope='module')
def recording(gait_fsm_mcap: Path) -> Run:
    return read_run(gait_fsm_mcap)


def test_foxglove_layout_names_existing_topics_and_fields(recording: Run) -> None:
    doc = json.loads((LAYOUTS / 'foxglove_knee.json').read_text())
    # every panel in the tree is configured, and every configured panel is in the tree
    assert sorted(_panels_in_tree(doc['layout'])) == sorted(doc['configById'])
    paths = foxglove_paths()
    topics = {t for t, _ in paths}
    assert topics <= TOPICS, topics - TOPICS
    assert set(MUST_SHOW) | {'/diagnostics'} <= topics
    for topic, field in paths:
        if topic.lstrip('/') not in RUN_TOPICS:
            continue  # /diagnostics: bridge runs only, not in a sim_plant recording
        if field:
            assert recording.series(topic, field)[1].size > 0, (topic, field)


def test_plotjuggler_layout_names_existing_topics_and_fields(recording: Run) -> None:
    curves = plotjuggler_curves()
    assert len(curves) == len(set(curves)) >= 10
    shown = set()
    for name in curves:
        assert re.fullmatch(r'(/[a-z_]+)+', name), name
        _plotjuggler_field(recording, name)
        shown |= {t for t in TOPICS if name.startswith(t + '/')}
    assert set(MUST_SHOW) <= shown


def test_a_wrong_name_is_caught(recording: Run) -> None:
    # the check itself can fail: a misspelt topic or field is refused
    with pytest.raises(AssertionError):
        _plotjuggler_field(recording, '/joint_state/knee/position')
    with pytest.raises(Exception):  # noqa: B017 - the reader's own error for a missing field
        _plotjuggler_field(recording, '/controller_state/knee_eror')
