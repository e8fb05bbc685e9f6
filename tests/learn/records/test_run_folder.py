"""A run folder's bookkeeping (``uavvlc/learn/records/run_folder.py``): a refused or failed resume in
place puts the run's Hydra metadata back; a failed start in a fresh folder leaves nothing, and
only a folder of Hydra's own files is removed; a checkpoint cannot choose where its run files go;
a second run in a folder that holds one is refused."""

import pytest

from runs import HYDRA_TEXTS, compose_run_16, hydra_files, hydra_run_folder, run_cli
from uavvlc.config import ConfigError
from uavvlc.train import train


def test_refused_in_place_resume_keeps_the_run_folders_metadata(tmp_path):
    folder, hydra_dir = tmp_path / "run", tmp_path / "run" / ".hydra"
    hydra_dir.mkdir(parents=True)
    (hydra_dir / "overrides.yaml").write_text("- algo=maddpg\n")
    train(compose_run_16("algo=maddpg"), folder, stop_after_frames=4, overrides=["algo=maddpg"], hydra_dir=hydra_dir)
    before = (folder / "config.yaml").read_text()
    last = folder / "checkpoints" / "last.pt"
    (hydra_dir / "overrides.yaml").write_text(f"- resume={last}\n- algo=ddpg\n")  # what Hydra writes on the retry
    with pytest.raises(ConfigError, match="algo.name"):
        train(compose_run_16(f"resume={last}", "algo=ddpg"), folder, overrides=["algo=ddpg"], hydra_dir=hydra_dir)
    assert (folder / "config.yaml").read_text() == before
    assert (hydra_dir / "overrides.yaml").read_text() == "- algo=maddpg\n"  # restored from the checkpoint


def test_a_failed_resume_in_place_puts_the_runs_hydra_metadata_back(tmp_path, monkeypatch, stopped):
    folder = tmp_path / "run"
    hydra_dir = hydra_run_folder(folder)
    train(compose_run_16("algo=maddpg"), folder, stop_after_frames=4, overrides=["algo=maddpg"], hydra_dir=hydra_dir)
    assert hydra_files(hydra_dir / "original") == HYDRA_TEXTS  # the run's own copy, kept when it started
    cut = folder / "checkpoints" / "cut.pt"
    cut.write_bytes((folder / "checkpoints" / "last.pt").read_bytes()[:5000])
    before = {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()}
    for bad in (folder / "checkpoints" / "nope.pt", cut):
        # the real Hydra rewrites .hydra/*.yaml for this attempt before uavvlc runs; then it is refused
        message = run_cli("train", monkeypatch, f"resume={bad}", f"hydra.run.dir={folder}", "progress=false")
        assert isinstance(message, str) and f"resume: {bad}" in message and "\n" not in message
        assert hydra_files(hydra_dir) == HYDRA_TEXTS, bad
        assert {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()} == before


def test_a_failed_start_in_a_fresh_folder_leaves_nothing(tmp_path, monkeypatch):
    folder = tmp_path / "fresh"
    message = run_cli("train", monkeypatch, "train.lr_actor=-1", f"hydra.run.dir={folder}")
    assert "train.lr_actor=-1.0: allowed a number > 0" in message
    assert not folder.exists()  # Hydra's .hydra/ and train.log of the attempt removed with it
    assert tmp_path.exists()


def test_only_a_folder_of_hydras_files_is_removed(tmp_path):
    from uavvlc.learn.records.run_folder import discard_failed_start

    for extra in ("notes.txt", ".hydra/original/config.yaml", "checkpoints/last.pt"):
        folder = tmp_path / extra.replace("/", "_")
        hydra_dir = hydra_run_folder(folder)
        (folder / extra).parent.mkdir(parents=True, exist_ok=True)
        (folder / extra).write_text("kept")
        assert not discard_failed_start(folder, hydra_dir, "train.log")
        assert (folder / extra).read_text() == "kept" and hydra_files(hydra_dir) == HYDRA_TEXTS
    folder = tmp_path / "only_hydra"
    assert discard_failed_start(folder, hydra_run_folder(folder), "train.log") and not folder.exists()


def test_a_checkpoint_cannot_choose_where_its_run_files_go(tmp_path):
    from uavvlc.learn.records.run_folder import restore_run_files

    hydra_dir = tmp_path / "run" / ".hydra"
    restore_run_files(hydra_dir, {"../../escaped.yaml": "x", "config.yaml": "seed: 1\n", "run.sh": "x"})
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["config.yaml"]


def test_a_second_run_in_a_folder_that_holds_one_is_refused(tmp_path, stopped):
    folder = tmp_path / "run"
    hydra_dir = hydra_run_folder(folder)
    train(compose_run_16(), folder, stop_after_frames=4, hydra_dir=hydra_dir)
    before = {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()}
    (hydra_dir / "overrides.yaml").write_text("- seed=1\n")  # what Hydra writes for the second start
    with pytest.raises(ConfigError, match="already holds a run .*metrics.csv.*resume="):
        train(compose_run_16("seed=1"), folder, overrides=["seed=1"], hydra_dir=hydra_dir)
    with pytest.raises(ConfigError, match="is not one of its checkpoints"):  # another run's checkpoint
        train(compose_run_16(f"resume={stopped}"), folder, overrides=[f"resume={stopped}"], hydra_dir=hydra_dir)
    assert {path: path.read_bytes() for path in folder.rglob("*") if path.is_file()} == before
