"""werofi_cg.outputs: the atomic writer and the output-folder claim (ownership, force, lock, cleanup)."""

import json
import shutil
import stat

import pytest

from werofi_cg.outputs import (
    FolderBusyError,
    OutputError,
    check_folder,
    claim,
    claim_file,
    publish_file,
    write_atomic,
)


def publish(folder, command, files, force=False, expected=()):
    with claim(folder, command, force, expected) as c:
        for name, text in files.items():
            (c.staging / name).write_text(text)
        return c.publish()


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_write_atomic_replaces_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "a.txt"
    write_atomic(path, "one")
    write_atomic(path, b"two")
    assert path.read_text() == "two"
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert listing(tmp_path) == ["a.txt"]

    class Boom(str):
        def encode(self, *args):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(path, Boom("x"))
    assert listing(tmp_path) == ["a.txt"] and path.read_text() == "two"


def test_publish_moves_everything_and_records_it(tmp_path):
    out = tmp_path / "out"
    paths = publish(out, "identify", {"fit.json": "{}", "errors.png": "png"})
    assert sorted(p.name for p in paths) == ["errors.png", "fit.json"]
    assert listing(out) == [".werofi-identify.json", "errors.png", "fit.json"]  # no staging, no lock
    record = json.loads((out / ".werofi-identify.json").read_text())
    assert record["command"] == "identify" and sorted(record["files"]) == ["errors.png", "fit.json"]


def test_without_force_an_earlier_output_is_refused_before_any_work(tmp_path):
    out = tmp_path / "out"
    publish(out, "identify", {"fit.json": "1", "experiment_a.png": "a"})
    with pytest.raises(OutputError, match=r"experiment_a.png exists; pass --force"):
        claim(out, "identify", expected=["errors.png"]).__enter__()  # the old plot would go
    assert listing(out) == [".werofi-identify.json", "experiment_a.png", "fit.json"]


def test_force_replaces_only_its_own_files_and_removes_its_stale_ones(tmp_path):
    out = tmp_path / "out"
    publish(out, "identify", {"fit.json": "1", "experiment_a.png": "a"})
    publish(out, "diagnose", {"diagnosis.json": "d", "failure_errors.png": "f"})
    (out / "notes.txt").write_text("mine")
    publish(out, "identify", {"fit.json": "2", "experiment_b.png": "b"}, force=True)
    assert (out / "fit.json").read_text() == "2"
    assert not (out / "experiment_a.png").exists()  # a stale plot never stays beside a new fit.json
    assert (out / "diagnosis.json").read_text() == "d" and (out / "failure_errors.png").exists()
    assert (out / "notes.txt").read_text() == "mine"


def test_a_file_it_did_not_write_is_never_replaced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "fit.json").write_text("a user's file")
    for force in (False, True):
        with pytest.raises(OutputError, match="not written by an earlier identify run"):
            publish(out, "identify", {"fit.json": "x"}, force=force, expected=["fit.json"])
    assert listing(out) == ["fit.json"] and (out / "fit.json").read_text() == "a user's file"


def test_a_file_changed_since_is_not_replaced_nor_removed(tmp_path):
    out = tmp_path / "out"
    publish(out, "identify", {"fit.json": "1", "experiment_a.png": "a"})
    (out / "fit.json").write_text("edited by hand")
    with pytest.raises(OutputError, match="changed since identify wrote it"):
        publish(out, "identify", {"fit.json": "2"}, force=True, expected=["fit.json"])
    assert (out / "fit.json").read_text() == "edited by hand"
    # An edited file the new run does not write is left alone and no longer recorded.
    (out / "fit.json").unlink()
    (out / "experiment_a.png").write_text("edited")
    publish(out, "identify", {"fit.json": "3"}, force=True)
    assert (out / "experiment_a.png").read_text() == "edited"
    assert "experiment_a.png" not in json.loads((out / ".werofi-identify.json").read_text())["files"]


def test_another_commands_file_is_never_replaced(tmp_path):
    out = tmp_path / "out"
    publish(out, "diagnose", {"diagnosis.json": "d"})
    with pytest.raises(RuntimeError, match="not one of its outputs"):
        publish(out, "identify", {"diagnosis.json": "x"}, force=True)
    assert (out / "diagnosis.json").read_text() == "d"


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: "", "--out '': empty path"),
        (lambda d: (d / "set").mkdir() or (d / "set" / "dataset.toml").write_text("") or d / "set", "holds a data set"),
        (lambda d: (d / "f").write_text("") or d / "f", "exists and is not a folder"),
        (lambda d: d / "no" / "such", "does not exist"),
    ],
)
def test_folders_that_can_never_take_outputs(tmp_path, make, message):
    folder = make(tmp_path)
    before = listing(tmp_path)
    with pytest.raises(OutputError, match=message):
        check_folder(folder)
    with pytest.raises(OutputError, match=message):
        claim(folder, "identify").__enter__()
    assert listing(tmp_path) == before


def test_one_run_per_command_and_folder(tmp_path):
    out = tmp_path / "out"
    with claim(out, "identify"):
        with pytest.raises(FolderBusyError, match="in use by another identify run"):
            claim(out, "identify").__enter__()
        with claim(out, "diagnose") as other:  # another command may share the folder
            (other.staging / "diagnosis.json").write_text("d")
            other.publish()
    assert listing(out) == [".werofi-diagnose.json", "diagnosis.json"]


def test_failure_inside_the_claim_leaves_nothing(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(KeyboardInterrupt), claim(out, "identify") as c:
        (c.staging / "fit.json").write_text("half")
        raise KeyboardInterrupt
    assert not out.exists()  # created by the claim, so removed with it
    existing = tmp_path / "old"
    existing.mkdir()
    with pytest.raises(ValueError), claim(existing, "identify") as c:
        (c.staging / "fit.json").write_text("half")
        raise ValueError
    assert listing(existing) == []


def test_a_dead_run_blocks_nothing_and_its_staging_is_removed(tmp_path):
    # What SIGKILL leaves: the lock file (the kernel dropped the flock) and a staging folder.
    out = tmp_path / "out"
    out.mkdir()
    (out / ".werofi-identify.lock").write_text("")
    dead = out / ".werofi-identify.staging-dead"
    dead.mkdir()
    (dead / "fit.json").write_text("half")
    (dead / ".werofi-staging").write_text(dead.name)  # the mark a run puts in its own staging folder
    (out / ".fit-backup").mkdir()  # a user's folder, named like the staging of versions before outputs.py
    publish(out, "identify", {"fit.json": "1"})
    assert listing(out) == [".fit-backup", ".werofi-identify.json", "fit.json"]


def test_a_foreign_manifest_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".werofi-identify.json").write_text("[1, 2]")
    with pytest.raises(OutputError, match="not a manifest this tool wrote"):
        claim(out, "identify").__enter__()


def test_single_file_outputs(tmp_path):
    own = tmp_path / "track.csv"
    publish_file(claim_file(own, "simulate"), "t,x,y\n0,0,0\n")
    with pytest.raises(OutputError, match="exists; pass --force"):
        claim_file(own, "simulate", False)
    publish_file(claim_file(own, "simulate", True), "t,x,y\n1,1,1\n")
    assert own.read_text() == "t,x,y\n1,1,1\n"
    foreign = tmp_path / "other.csv"
    foreign.write_text("t,x,y\n0,0,0\n")
    with pytest.raises(OutputError, match="was not written by simulate"):
        claim_file(foreign, "simulate", True)
    # A CSV listed by the data set beside it, even one simulate wrote.
    (tmp_path / "dataset.toml").write_text('name = "s"\n[[experiment]]\nname = "a"\nfile = "track.csv"\n')
    with pytest.raises(OutputError, match="part of the data set"):
        claim_file(own, "simulate", True)
    with pytest.raises(OutputError, match="empty path"):
        claim_file("", "simulate", True)
    listed = [".werofi-simulate.json", "dataset.toml", "other.csv", "track.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == listed


def _old_synth_set(folder, csvs=("a.csv",), listed=None, generator="werofi_cg.synth"):
    """A data set as synth wrote it before manifests: dataset.toml, synth.json, CSVs, no .werofi-synth.json."""
    folder.mkdir()
    listed = list(csvs) if listed is None else listed
    rows = "".join(f'[[experiment]]\nname = "{n[:-4]}"\nfile = "{n}"\n' for n in listed)
    (folder / "dataset.toml").write_text('name = "s"\n' + rows)
    truth = {"generator": generator, "experiments": [{"name": n[:-4], "file": n} for n in csvs]}
    (folder / "synth.json").write_text(json.dumps(truth))
    for name in {*csvs, *listed}:
        (folder / name).write_text("t,x,y\n")
    return folder


def test_synth_never_replaces_a_set_it_wrote_before_manifests(tmp_path):
    # Without a record of the hashes, an edited set cannot be told from an untouched one.
    out = _old_synth_set(tmp_path / "set", csvs=("a.csv", "b.csv"))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for force in (False, True):
        with pytest.raises(OutputError, match="synth wrote before it kept an ownership record"):
            publish(out, "synth", {"dataset.toml": "new", "synth.json": "{}", "a.csv": "1"}, force=force)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize(
    "kw",
    [
        {"generator": "a pool in Beijing"},
        {"csvs": ("../a.csv",)},  # a truth file naming a file outside the folder adopts nothing
        {"csvs": ("a.csv",), "listed": ["a.csv", "pool.csv"]},  # a measured run added to the manifest
    ],
)
def test_synth_never_adopts_a_set_it_did_not_write(tmp_path, kw):
    (tmp_path / "x").mkdir()
    out = _old_synth_set(tmp_path / "x" / "set", **kw)
    refused = "dataset.toml exists and is not written by an earlier synth run|before it kept an ownership record"
    with pytest.raises(OutputError, match=refused):
        publish(out, "synth", {"dataset.toml": "new"}, force=True, expected=["dataset.toml"])
    assert (out / "dataset.toml").read_text().startswith('name = "s"')


def test_the_bundled_demo_counts_as_synths_own(tmp_path):
    from werofi_cg.measurements.synth import DEMO

    out = tmp_path / "demo"
    shutil.copytree(DEMO, out)
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith(".werofi-"))
    with claim(out, "synth", True, expected=names):  # every file of it may be regenerated
        pass
    assert sorted(p.name for p in out.iterdir()) == [".werofi-synth.json", *names]
