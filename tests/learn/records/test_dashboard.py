"""Where a run's metrics go besides ``metrics.csv`` (``uavvlc/learn/records/dashboard.py``): every row
of ``metrics.csv`` reaches every open dashboard, with and without the evaluation worker and on every
kind of end (done, a signal, NaN, an error), then the run's summary; TensorBoard's event files and
wandb's offline run hold them; several dashboards at once; a resumed run's dashboards are whole."""

import csv
import json

import pytest
from omegaconf import OmegaConf

from helpers import poison_critic_loss
from runs import compose_run
from uavvlc.config import ConfigError
from uavvlc.learn.compose import to_run_config
from uavvlc.learn.records import dashboard
from uavvlc.learn.run.experiment import Experiment
from uavvlc.train import train

BOTH = "logger=[csv,wandb,tensorboard]"


class Recorder:
    """A dashboard that keeps what it is given (stands in for wandb: the same three calls)."""

    opened: list = []

    def __init__(self, run, out, name):
        self.name, self.rows, self.summaries, self.failed, self.videos = name, [], [], None, []
        Recorder.opened.append(self)

    def row(self, metrics, step):
        self.rows.append((step, metrics))

    def summary(self, numbers, text, step):
        self.summaries.append((numbers, json.loads(text.strip("`\n"))))

    def close(self, failed):
        self.failed = failed

    def video(self, path, step):
        self.videos.append((step, path))


@pytest.fixture
def recorder(monkeypatch):
    Recorder.opened = []
    monkeypatch.setattr(dashboard, "DASHBOARDS", {**dashboard.DASHBOARDS, "wandb": Recorder})
    return Recorder.opened


def csv_rows(folder):
    with open(folder / "metrics.csv") as handle:
        return list(csv.DictReader(handle))


def assert_every_row_arrived(folder, recorded):
    """The dashboard's rows are metrics.csv's, frame by frame and value by value (evaluations too)."""
    table = csv_rows(folder)
    assert [step for step, _ in recorded.rows] == [int(row["frame"]) for row in table]
    for (_, metrics), row in zip(recorded.rows, table, strict=True):
        assert {k for k, v in row.items() if v != ""} == {*metrics, "frame"}
        assert metrics["train/reward"] == pytest.approx(float(row["train/reward"]))
        if row.get("eval/steady_reward"):
            assert metrics["eval/steady_reward"] == pytest.approx(float(row["eval/steady_reward"]))


def tensorboard_scalars(folder):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (run,) = (folder / "tensorboard").iterdir()
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


# without the worker every row is written as its frame ends (the simpler path): slow only
@pytest.mark.parametrize("worker", [True, pytest.param(False, marks=pytest.mark.slow)], ids=["worker", "no_worker"])
def test_every_row_and_the_summary_reach_every_dashboard(tmp_path, recorder, worker):
    summary = train(compose_run(BOTH, f"train.evaluation_worker={worker}"), tmp_path)
    (recorded,) = recorder
    assert_every_row_arrived(tmp_path, recorded)
    assert sum("eval/steady_reward" in m for _, m in recorded.rows) == 2  # frames 4 and 8
    (numbers, whole), failed = recorded.summaries[0], recorded.failed
    assert failed is False and whole == json.loads((tmp_path / "summary.json").read_text())
    for key in ("final_eval", "heuristic_policy_eval", "ceiling_policy_eval", "random_policy_eval"):
        assert numbers[f"{key}/steady_reward"] == pytest.approx(summary[key]["steady_reward"])
    scalars = tensorboard_scalars(tmp_path)
    assert [step for step, _ in scalars["train/reward"]] == list(range(1, 9))
    assert [step for step, _ in scalars["eval/steady_reward"]] == [4, 8]
    assert scalars["summary/final_eval/steady_reward"][0][1] == pytest.approx(summary["final_eval"]["steady_reward"])


def test_a_signal_a_nan_and_an_error_still_deliver_every_row_and_the_summary(tmp_path, recorder, monkeypatch):
    train(compose_run(BOTH), tmp_path / "signal", stop_after_frames=5)  # acts as SIGTERM after frame 5
    poison_critic_loss(monkeypatch)
    with pytest.raises(RuntimeError, match="loss_local_critic is nan"):
        train(compose_run(BOTH), tmp_path / "nan")
    monkeypatch.undo()
    monkeypatch.setattr(dashboard, "DASHBOARDS", {**dashboard.DASHBOARDS, "wandb": Recorder})

    def broken(self, final):
        raise ValueError("a bug in the final evaluation")

    monkeypatch.setattr(Experiment, "_final_evaluations", broken)
    with pytest.raises(ValueError, match="a bug"):
        train(compose_run(BOTH), tmp_path / "error")
    signal, nan, error = recorder
    for name, recorded, failed in (("signal", signal, False), ("nan", nan, True), ("error", error, True)):
        assert_every_row_arrived(tmp_path / name, recorded)
        assert recorded.failed is failed
        ((_, whole),) = recorded.summaries
        assert whole == json.loads((tmp_path / name / "summary.json").read_text())
    assert signal.summaries[0][1]["stopped_by"] == "stop_after_frames" and len(signal.rows) == 5
    assert "nan" in nan.summaries[0][1]["error"] and "a bug" in error.summaries[0][1]["error"]
    assert len(tensorboard_scalars(tmp_path / "error")["train/reward"]) == 8


def test_a_resumed_runs_dashboards_hold_every_row_of_its_metrics(tmp_path, recorder):
    train(compose_run(BOTH), tmp_path, stop_after_frames=3)
    train(compose_run(BOTH, f"resume={tmp_path / 'checkpoints' / 'last.pt'}"), tmp_path)
    first, resumed = recorder
    assert [step for step, _ in first.rows] == [1, 2, 3]
    assert resumed.name == f"{tmp_path.name}-resumed-at-frame-3"
    assert_every_row_arrived(tmp_path, resumed)


def test_wandb_logger_works_offline(tmp_path, monkeypatch):
    """The real wandb, offline: one run under the run folder, its rows and summary in its file."""
    monkeypatch.setenv("WANDB_SILENT", "true")
    train(compose_run("logger=wandb"), tmp_path)
    (run,) = (tmp_path / "wandb").glob("offline-run-*")
    (data,) = run.glob("*.wandb")
    logged = data.read_bytes()
    for key in (b"train/reward", b"eval/steady_reward", b"final_eval/steady_reward", b"ceiling_policy_eval/reward"):
        assert key in logged


def test_logger_choices_merge_and_an_old_single_logger_config_still_reads():
    assert to_run_config(compose_run(BOTH)).logger.dashboards() == ["wandb", "tensorboard"]
    assert to_run_config(compose_run("logger=tensorboard")).logger.dashboards() == ["tensorboard"]
    assert to_run_config(compose_run()).logger.dashboards() == []
    stored = OmegaConf.to_container(compose_run())  # as a run folder's config.yaml held it before
    for backend, dashboards in (("csv", []), ("wandb", ["wandb"]), ("tensorboard", ["tensorboard"])):
        stored["logger"] = {"backend": backend, "project": "p", "wandb_mode": "offline"}
        assert to_run_config(stored).logger.dashboards() == dashboards
    stored["logger"] = {"backend": "mlflow"}
    with pytest.raises(ConfigError, match="logger.backend='mlflow': allowed csv, wandb or tensorboard"):
        to_run_config(stored)


def test_an_evaluation_video_per_periodic_evaluation_in_the_folder_and_the_dashboards(tmp_path, recorder):
    """logger.video: a GIF of the evaluation's first scenario, a picture at each of its 5 frames."""
    from PIL import Image

    from uavvlc.learn.compose import to_run_config
    from uavvlc.learn.designs.env import make_env
    from uavvlc.learn.evaluation.video import evaluation_frames

    train(compose_run(BOTH, "logger.video=true"), tmp_path)
    (recorded,) = recorder
    gifs = sorted((tmp_path / "videos").glob("*.gif"))
    assert [p.name for p in gifs] == ["eval_frame_0000004.gif", "eval_frame_0000008.gif"]
    assert recorded.videos == [(4, gifs[0]), (8, gifs[1])]
    with Image.open(gifs[0]) as gif:
        assert gif.n_frames == 5 and gif.size == (720, 360)
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (run,) = (tmp_path / "tensorboard").iterdir()
    events = EventAccumulator(str(run), size_guidance={"images": 0})
    events.Reload()
    assert [(i.step, i.encoded_image_string) for i in events.Images("eval/video")] == [
        (4, gifs[0].read_bytes()),
        (8, gifs[1].read_bytes()),
    ]
    # any policy on any env: a picture per frame of its episode, the top and side views side by side
    run_config = to_run_config(compose_run())
    env = make_env(run_config, 2, seed=run_config.train.eval_seed)
    frames = evaluation_frames(lambda td: td.set(env.action_key, env.full_action_spec[env.action_key].zero()), env, 7)
    assert len(frames) == 5 and frames[0].shape == (360, 720, 3)
