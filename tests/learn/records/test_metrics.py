"""The run's CSV table (``uavvlc/learn/records/metrics.py``): a refused row leaves whole rows."""

import errno

import pytest


def test_a_refused_metrics_row_leaves_whole_rows(tmp_path, monkeypatch):
    from uavvlc.learn.records import metrics
    from uavvlc.learn.records.run_folder import RecordWriteError

    table = metrics.CsvTable(tmp_path / "metrics.csv")
    table.append({"frame": 1, "x": 0.5})
    before = (tmp_path / "metrics.csv").read_text()

    class FullDisk:  # half a row written, then the disk is full
        def __init__(self, handle, fieldnames):
            self.handle = handle

        def writerow(self, row):
            self.handle.write("2,0.")
            self.handle.flush()
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(metrics.csv, "DictWriter", FullDisk)
    with pytest.raises(RecordWriteError, match="metrics.csv: No space left on device"):
        table.append({"frame": 2, "x": 0.25})
    assert (tmp_path / "metrics.csv").read_text() == before
