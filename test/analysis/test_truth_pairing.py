"""The ground truth of simulated devices in a process of their own is stamped when they handle
the SYNC, after the bridge stamped the joint state it sent that SYNC for: each row takes the
first truth after its stamp, within one period, and a row whose own-stamp truth exists keeps
it (the in-process layout, unchanged)."""
from __future__ import annotations

import numpy as np

from csea_ros.analysis.columns import _truth_after

MS = 1_000_000


def test_rows_take_the_first_truth_after_their_stamp_within_a_period() -> None:
    rows = np.array([0, 4 * MS, 8 * MS, 12 * MS, 16 * MS], dtype=np.int64)
    # truth 0.3 ms after each SYNC, out of order as the recorder may store them; the SYNC of
    # the row at 12 ms was lost (its next truth is the 16 ms one: a period away)
    truth = np.array([8 * MS + 300_000, 300_000, 4 * MS + 300_000, 16 * MS + 300_000],
                     dtype=np.int64)
    ig = _truth_after(np.full(rows.size, -1), rows, truth, 0.004)
    assert ig.tolist() == [1, 2, 0, -1, 3]


def test_a_row_with_a_truth_of_its_own_stamp_keeps_it() -> None:
    rows = np.array([0, 4 * MS], dtype=np.int64)
    truth = np.array([0, 4 * MS, 4 * MS + 1], dtype=np.int64)
    assert _truth_after(np.array([0, 1]), rows, truth, 0.004).tolist() == [0, 1]
