"""Nothing outside --out is touched and no file a command did not write is replaced (issue 27, items 1-8).

Every case is the command line run as a user (or an attacker who can write into a shared
output folder) would run it; it must end in exit code 2 and one line on stderr, with the
fingerprint of the work folder (the output folder and a sentinel folder beside it)
unchanged. Cases where a run must succeed say exactly what it adds.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import time
from pathlib import Path

import pytest
from hostile import BASELINE, QUICK_FIT, assert_refused, cli, popen, sha256, snapshot

from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.outputs.locks import Lock

SECRET = "root:x:0:0:the first line of a file the tool must never echo\n"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    runs = [Spec("f2.00", 2.0, duration=6.0), Spec("f3.00", 3.0, duration=6.0)]
    return make_dataset(tmp_path_factory.mktemp("data") / "set", runs, {}, noise=0.001, seed=3)


@pytest.fixture(scope="module")
def fit(tmp_path_factory):
    path = tmp_path_factory.mktemp("fit") / "fit.json"
    path.write_text(json.dumps({"parameters": BASELINE}))
    return path


@pytest.fixture
def work(tmp_path):
    """tmp/work with out/ (empty) and sentinel/ beside it: victim.txt, victim.json."""
    w = tmp_path / "work"
    (w / "out").mkdir(parents=True)
    (w / "sentinel").mkdir()
    (w / "sentinel" / "victim.txt").write_text("a user's file outside --out\n")
    (w / "sentinel" / "victim.json").write_text('{"parameters": {}}\n')
    (w / "sentinel" / "secret.txt").write_text(SECRET)
    return w


def argv(command: str, w: Path, dataset: Path, fit: Path) -> list[str]:
    """A run of ``command`` into w/out that would succeed on an empty folder, with --force."""
    out = str(w / "out")
    return {
        "identify": [str(dataset), "--out", out, "--quiet", "--force", *QUICK_FIT],
        "diagnose": [str(dataset), "--fit", str(fit), "--out", out, "--top", "0", "--quiet", "--force"],
        "design": [str(dataset), "--fit", str(fit), "--out", out, "--budget", "1", "--quiet", "--force"],
        "synth": ["--out", out, "--experiment", "name=a,f=2,duration=3", "--force"],
        "sweep": ["--frequency", "3", "--amplitude", "0.07", "--max-duration", "10", "--workers", "1", "--out", out],
        "simulate": ["--duration", "2", "--out", str(w / "out" / "s.csv"), "--force"],
        "effect": ["new", "tether_drag", "--out", out, "--force"],
        "fmu": ["--out", str(w / "out" / "m.fmu"), "--force"],
    }[command]


def plant(folder: Path, command: str, files: dict[str, object], **record: object) -> None:
    """A manifest as an attacker writes one: this tool's format, listing what they like."""
    doc = {"format": 1, "command": command, "files": files} | record
    (folder / f".werofi-{command}.json").write_text(json.dumps(doc))


def victim_listed(name_of):
    """Prepare: a manifest of ``command`` listing the sentinel's victim (by ``name_of(w)``) with its true hash."""

    def prepare(w, command):
        victim = w / "sentinel" / "victim.txt"
        plant(w / "out", command, {name_of(w): [sha256(victim)]})

    return prepare


ABSOLUTE = victim_listed(lambda w: str(w / "sentinel" / "victim.txt"))
RELATIVE = victim_listed(lambda w: "../sentinel/victim.txt")


def _user_file_listed(w, command):
    (w / "out" / "notes.txt").write_text("mine")
    plant(w / "out", command, {"notes.txt": [sha256(w / "out" / "notes.txt")]})


def _tool_file_listed(w, command):
    plant(w / "out", command, {f".werofi-{command}.lock": ["0" * 64]})


def _wrong_command(w, command):
    plant(w / "out", "identify" if command != "identify" else "diagnose", {})
    os.rename(w / "out" / f".werofi-{'identify' if command != 'identify' else 'diagnose'}.json",
              w / "out" / f".werofi-{command}.json")  # fmt: skip


def _format_2(w, command):
    plant(w / "out", command, {}, format=2)


def _bad_hash(w, command):
    plant(w / "out", command, {"fit.json": ["not a hash"]})


def _manifest_link(w, command):
    plant(w / "sentinel", command, {})
    os.symlink(w / "sentinel" / f".werofi-{command}.json", w / "out" / f".werofi-{command}.json")


def _manifest_fifo(w, command):
    os.mkfifo(w / "out" / f".werofi-{command}.json")


def _manifest_deep(w, command):
    (w / "out" / f".werofi-{command}.json").write_text("[" * 200_000 + "]" * 200_000)


def _manifest_huge(w, command):
    (w / "out" / f".werofi-{command}.json").write_text('{"files": {}, "pad": "' + "x" * 2**21 + '"}')


MANIFESTS = [
    ("identify", ABSOLUTE, "is not a file identify writes into this folder"),
    ("identify", RELATIVE, "'../sentinel/victim.txt', which is not a file identify writes"),
    ("identify", _user_file_listed, "'notes.txt', which is not a file identify writes"),
    ("identify", _tool_file_listed, "'.werofi-identify.lock', which is not a file identify writes"),
    ("identify", _wrong_command, "is not a manifest this tool wrote (expected format 1 and command 'identify')"),
    ("identify", _format_2, "expected format 1"),
    ("identify", _bad_hash, "the entry of 'fit.json' is not a list of SHA-256 hashes"),
    ("identify", _manifest_link, "not a regular file"),
    ("identify", _manifest_fifo, "not a regular file"),
    ("identify", _manifest_deep, "not UTF-8 JSON"),
    ("identify", _manifest_huge, "over 1 MiB"),
    ("diagnose", ABSOLUTE, "which is not a file diagnose writes"),
    ("diagnose", RELATIVE, "which is not a file diagnose writes"),
    ("design", RELATIVE, "which is not a file design writes"),
    ("synth", ABSOLUTE, "which is not a file synth writes"),
    ("synth", RELATIVE, "which is not a file synth writes"),
    ("sweep", RELATIVE, "which is not a file sweep writes"),
    ("sweep", _manifest_link, "not a regular file"),
    ("simulate", RELATIVE, "which is not a file simulate writes"),
    ("effect", ABSOLUTE, "which is not a file effect writes"),
]


@pytest.mark.parametrize(
    ("command", "prepare", "message"), MANIFESTS, ids=[f"{c}-{p.__name__}" for c, p, _ in MANIFESTS]
)
def test_a_planted_manifest_is_never_believed(work, dataset, fit, command, prepare, message):
    prepare(work, command)
    before = snapshot(work)
    assert_refused(cli(command, *argv(command, work, dataset, fit), timeout=60), message)
    assert snapshot(work) == before


# --------------------------------------------------------------------------- links, FIFOs and locks


def _fit_json_links_out(w):
    # The manifest is right about the hash, but fit.json is a link out of the folder.
    os.symlink(w / "sentinel" / "victim.json", w / "out" / "fit.json")
    plant(w / "out", "identify", {"fit.json": [sha256(w / "sentinel" / "victim.json")]})


def _plot_links_out(w):
    os.symlink(w / "sentinel" / "victim.txt", w / "out" / "errors.png")


def _lock(command, kind):
    def prepare(w):
        name = f".werofi-{command}.lock"
        if command in ("simulate", "effect", "fmu"):  # a single file's lock: named by the hash of its name
            target = {"simulate": "s.csv", "effect": "tether_drag.py", "fmu": "m.fmu"}[command]
            name = f".werofi-{command}.{hashlib.sha256(target.encode()).hexdigest()[:16]}.lock"
        path = w / "out" / name
        if kind == "link":
            os.symlink(w / "sentinel" / "created-through-the-lock", path)
        elif kind == "fifo":
            os.mkfifo(path)
        else:
            path.mkdir()

    prepare.__name__ = f"{command}_lock_{kind}"
    return prepare


def _table_links_out(w):
    os.symlink(w / "sentinel" / "victim.txt", w / "out" / "table.md")


def _sim_link(w):
    os.symlink(w / "sentinel" / "victim.txt", w / "out" / "s.csv")


def _sim_dangling(w):
    os.symlink(w / "sentinel" / "new.csv", w / "out" / "s.csv")


def _sim_fifo(w):
    os.mkfifo(w / "out" / "s.csv")


LINKS = [
    ("identify", _fit_json_links_out, "fit.json was changed since identify wrote it"),
    ("identify", _plot_links_out, "errors.png exists and is not written by an earlier identify run"),
    ("identify", _lock("identify", "link"), "a symbolic link where this tool keeps its lock file"),
    ("identify", _lock("identify", "fifo"), "not a regular file where this tool keeps its lock file"),
    ("diagnose", _lock("diagnose", "folder"), "not a regular file where this tool keeps its lock file"),
    ("synth", _lock("synth", "link"), "a symbolic link where this tool keeps its lock file"),
    ("sweep", _lock("sweep", "link"), "a symbolic link where this tool keeps its lock file"),
    ("sweep", _table_links_out, "table.md is a symbolic link; it is never replaced"),
    ("simulate", _lock("simulate", "link"), "a symbolic link where this tool keeps its lock file"),
    ("effect", _lock("effect", "link"), "a symbolic link where this tool keeps its lock file"),
    ("fmu", _lock("fmu", "link"), "a symbolic link where this tool keeps its lock file"),
    ("simulate", _sim_link, "is a symbolic link; an output is never written over one"),
    ("simulate", _sim_dangling, "is a symbolic link; an output is never written over one"),
    ("simulate", _sim_fifo, "is a FIFO (named pipe); an output is never written over one"),
]


@pytest.mark.parametrize(("command", "prepare", "message"), LINKS, ids=[f"{c}-{p.__name__}" for c, p, _ in LINKS])
def test_links_fifos_and_planted_locks_lead_nowhere(work, dataset, fit, command, prepare, message):
    prepare(work)
    before = snapshot(work)
    assert_refused(cli(command, *argv(command, work, dataset, fit), timeout=60), message)
    assert snapshot(work) == before
    assert not (work / "sentinel" / "created-through-the-lock").exists()


def test_servo_figure_through_a_link_is_refused(work):
    os.symlink(work / "sentinel" / "victim.txt", work / "out" / "fig.png")
    before = snapshot(work)
    done = cli("simulate", "--duration", "2", "--servo-figure", str(work / "out" / "fig.png"), "--force")
    assert_refused(done, "--servo-figure", "is a symbolic link")
    assert snapshot(work) == before


def test_a_dangling_out_link_says_so(work, dataset):
    os.symlink(work / "sentinel" / "gone", work / "link")
    before = snapshot(work)
    done = cli("identify", str(dataset), "--out", str(work / "link"), "--quiet")
    assert_refused(done, "a symbolic link to", "which does not exist")
    assert snapshot(work) == before


# --------------------------------------------------------------------------- files the command did not write


def _earlier_sweep_then(edit):
    def prepare(w, dataset, fit):
        done = cli("sweep", *argv("sweep", w, dataset, fit))
        assert done.returncode == 0, done.stderr
        edit(w / "out")

    prepare.__name__ = edit.__name__
    return prepare


def _users_table(out):
    (out / "table.md").write_text("my own table\n")


def _users_map(out):
    (out / "speed_map.png").write_bytes(b"\x89PNG my own picture")


def _sweep_json_of_a_user(w, dataset, fit):
    (w / "out" / "sweep.json").write_text('{"mine": true}\n')


def _rows_of_a_user(w, dataset, fit):
    (w / "out" / "rows.csv").write_text("i,f,a,b\n1,2,3,4\n")


NEVER_REPLACED = [
    ("sweep", _sweep_json_of_a_user, [], "sweep.json exists and is not written by an earlier sweep run"),
    ("sweep", _sweep_json_of_a_user, ["--force"], "sweep.json exists and is not written by an earlier sweep run"),
    ("sweep", _rows_of_a_user, ["--resume"], "rows.csv"),
    ("sweep", _earlier_sweep_then(_users_table), ["--force"], "table.md was changed since sweep wrote it"),
    ("sweep", _earlier_sweep_then(_users_map), ["--force"], "speed_map.png was changed since sweep wrote it"),
    ("sweep", _earlier_sweep_then(_users_table), ["--resume"], "table.md was changed since sweep wrote it"),
]


@pytest.mark.parametrize(
    ("command", "prepare", "extra", "message"),
    NEVER_REPLACED,
    ids=[f"{p.__name__}{e}" for _, p, e, _ in NEVER_REPLACED],
)
def test_sweep_never_replaces_a_file_it_did_not_write(work, dataset, fit, command, prepare, extra, message):
    prepare(work, dataset, fit)
    before = snapshot(work)
    assert_refused(cli(command, *argv(command, work, dataset, fit), *extra), message)
    assert snapshot(work) == before


def test_sweep_resume_with_junk_appended_is_refused(work, dataset, fit):
    assert cli("sweep", *argv("sweep", work, dataset, fit)).returncode == 0
    rows = work / "out" / "rows.csv"
    for junk in (b"\xff\xfe\x00\x01 binary\n", b"\x00\x9c\xff junk without a newline"):
        clean = rows.read_bytes()
        rows.write_bytes(clean + junk)
        before = snapshot(work)
        assert_refused(cli("sweep", *argv("sweep", work, dataset, fit), "--resume"), "not a sweep's rows file")
        assert_refused(cli("sweep", *argv("sweep", work, dataset, fit), "--force"), "rows.csv was changed since")
        assert snapshot(work) == before
        rows.write_bytes(clean)


def _simulated_then_edited(w):
    assert cli("simulate", "--duration", "2", "--out", str(w / "out" / "s.csv")).returncode == 0
    with open(w / "out" / "s.csv", "a") as fh:
        fh.write("my note\n")


def _template_then_edited(w):
    assert cli("effect", "new", "tether_drag", "--out", str(w / "out")).returncode == 0
    with open(w / "out" / "tether_drag.py", "a") as fh:
        fh.write("# my physics\n")


def _users_effect_file(w):
    (w / "out" / "tether_drag.py").write_text("# mine\n")


def _users_fmu(w):
    (w / "out" / "m.fmu").write_bytes(b"PK\x03\x04 someone else's FMU")


EDITED = [
    ("simulate", _simulated_then_edited, "s.csv was changed since simulate wrote it"),
    ("effect", _template_then_edited, "tether_drag.py was changed since effect wrote it"),
    ("effect", _users_effect_file, "tether_drag.py exists and was not written by effect"),
    ("fmu", _users_fmu, "m.fmu exists and was not written by fmu"),
]


@pytest.mark.parametrize(("command", "prepare", "message"), EDITED, ids=[p.__name__ for _, p, _ in EDITED])
def test_an_edited_output_is_never_replaced_even_with_force(work, dataset, fit, command, prepare, message):
    prepare(work)
    before = snapshot(work)
    assert_refused(cli(command, *argv(command, work, dataset, fit)), message)
    assert snapshot(work) == before


def test_force_replaces_an_unchanged_own_file(work, dataset, fit):
    for _ in range(2):
        done = cli("effect", *argv("effect", work, dataset, fit))
        assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (work / "out").iterdir()) == [".werofi-effect.json", "tether_drag.py"]


def _old_synth_set(w, edit: bool):
    out = w / "out"
    done = cli("synth", "--out", str(out), "--experiment", "name=a,f=2,duration=3")
    assert done.returncode == 0, done.stderr
    (out / ".werofi-synth.json").unlink()  # as synth wrote it before ownership records
    if edit:
        (out / "a.csv").write_text((out / "a.csv").read_text().replace("0.0", "0.5", 5))


@pytest.mark.parametrize("edited", [True, False], ids=["edited", "unedited"])
def test_synth_force_never_rewrites_a_set_without_a_record(work, edited):
    _old_synth_set(work, edited)
    before = snapshot(work)
    done = cli("synth", "--out", str(work / "out"), "--experiment", "name=a,f=2,duration=3", "--force")
    assert_refused(done, "a data set synth wrote before it kept an ownership record")
    assert snapshot(work) == before


@pytest.mark.parametrize("other", ["identify", "diagnose"])
def test_synth_never_writes_into_another_commands_output_folder(work, other):
    plant(work / "out", other, {})
    before = snapshot(work)
    done = cli("synth", "--out", str(work / "out"), "--experiment", "name=a,f=2,duration=3")
    assert_refused(done, f"holds the outputs of {other}", "a data set gets a folder of its own")
    assert snapshot(work) == before


# --------------------------------------------------------------------------- messages never echo a file


def test_a_track_linked_to_a_foreign_file_is_not_echoed(work, dataset):
    data = work / "set"
    data.mkdir()
    (data / "dataset.toml").write_text((dataset / "dataset.toml").read_text())
    (data / "f3.00.csv").write_text((dataset / "f3.00.csv").read_text())
    os.symlink(work / "sentinel" / "secret.txt", data / "f2.00.csv")
    before = snapshot(work)
    err = assert_refused(cli("identify", str(data), "--out", str(work / "out"), "--quiet"), "f2.00.csv line 1")
    assert "root" not in err and "echo" not in err and "not the header of a track" in err
    assert snapshot(work) == before


def test_a_manifest_naming_an_absolute_file_is_refused_unread(work, dataset):
    data = work / "set"
    data.mkdir()
    text = (
        (dataset / "dataset.toml").read_text().replace('"f2.00.csv"', json.dumps(str(work / "sentinel" / "secret.txt")))
    )
    (data / "dataset.toml").write_text(text)
    before = snapshot(work)
    err = assert_refused(cli("identify", str(data), "--out", str(work / "out"), "--quiet"), "an absolute path")
    assert "root:x" not in err
    assert snapshot(work) == before


# --------------------------------------------------------------------------- user folders and staging


def test_user_folders_named_like_staging_survive_a_run(work, dataset, fit):
    out = work / "out"
    for name in (".fit-backup", ".diagnose-2024", ".werofi-identify.staging-mine", ".werofi-diagnose.staging-x"):
        (out / name).mkdir()
        (out / name / "keep.txt").write_text("mine")
    # Named and marked like a dead run's staging, but holding a folder: not the tool's shape, kept.
    odd = out / ".werofi-identify.staging-odd"
    (odd / "sub").mkdir(parents=True)
    (odd / ".werofi-staging").write_text(odd.name)
    os.symlink(work / "sentinel", out / ".werofi-identify.staging-link")
    before = snapshot(work)
    for command in ("identify", "diagnose"):
        done = cli(command, *argv(command, work, dataset, fit))
        assert done.returncode == 0, done.stderr
    after = snapshot(work)
    assert {k: v for k, v in after.items() if k in before} == before  # nothing of before changed or went
    added = sorted(Path(k).name for k in set(after) - set(before))
    assert ".werofi-identify.json" in added and "fit.json" in added and "diagnosis.json" in added
    assert not any("staging" in name or name.endswith(".lock") for name in added)


def test_out_inside_a_data_set_warns(work, dataset, fit):
    data = work / "set"
    data.mkdir()
    for name in ("dataset.toml", "f2.00.csv", "f3.00.csv"):
        (data / name).write_bytes((dataset / name).read_bytes())
    done = cli("diagnose", str(data), "--fit", str(fit), "--out", str(data / "results"), "--top", "0", "--quiet")
    assert done.returncode == 0, done.stderr
    assert any("lies inside the data set folder" in line for line in done.stderr.splitlines()), done.stderr


def test_simulate_into_a_data_set_folder_warns_and_never_overwrites_a_run(work, dataset):
    data = work / "set"
    data.mkdir()
    for name in ("dataset.toml", "f2.00.csv", "f3.00.csv"):
        (data / name).write_bytes((dataset / name).read_bytes())
    done = cli("simulate", "--duration", "2", "--out", str(data / "extra.csv"))
    assert done.returncode == 0 and "a new file in the folder of the data set" in done.stderr, done.stderr
    before = snapshot(work)
    assert_refused(
        cli("simulate", "--duration", "2", "--out", str(data / "f2.00.csv"), "--force"), "part of the data set"
    )
    assert snapshot(work) == before


# --------------------------------------------------------------------------- concurrent runs


def _race(runs: list) -> list[tuple[int, str]]:
    return [(p.wait(timeout=300), p.stderr.read()) for p in runs]


@pytest.mark.parametrize("command", ["simulate", "sweep", "synth"])
def test_two_runs_into_one_output_one_wins(work, dataset, fit, command):
    args = argv(command, work, dataset, fit)
    if command == "simulate":
        args = ["--duration", "40", "--out", str(work / "out" / "s.csv")]
    elif command == "synth":
        args = ["--out", str(work / "out"), "--experiment", "name=a,f=2,duration=20"]
    done = _race([popen(command, *args) for _ in range(2)])
    codes = sorted(code for code, _ in done)
    assert codes == [0, 2], done
    loser = next(err for code, err in done if code == 2).strip().splitlines()
    assert len(loser) == 1 and ("in use by another" in loser[0] or "exists" in loser[0]), loser
    leftovers = [p.name for p in (work / "out").iterdir() if "staging" in p.name or p.name.endswith(".lock")]
    assert not leftovers and not any(".werofi-tmp-" in p.name for p in (work / "out").iterdir())


# --------------------------------------------------------------------------- workers die with their parent


def _children(pid: int) -> set[int]:
    found = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.add(int(entry))
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


@pytest.mark.slow
@pytest.mark.parametrize("command", ["sweep", "identify"])
def test_kill_9_leaves_no_worker_and_no_lock(work, dataset, fit, command):
    if command == "sweep":
        args = ["--frequency", "1:5:9", "--amplitude", "0.06,0.08", "--max-duration", "60", "--workers", "2"]
        args += ["--out", str(work / "out")]
    else:
        args = [*argv("identify", work, dataset, fit), "--bootstrap", "20", "--workers", "2"]
    proc = popen(command, *args, start_new_session=True)
    deadline = time.monotonic() + 120
    workers: set[int] = set()
    while len(workers) < 2 and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        workers = {p for p in _children(proc.pid) if "python" in Path(f"/proc/{p}/cmdline").read_bytes().decode()}
        time.sleep(0.1)
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 10
    while _alive(workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(workers), "workers outlived their parent"
    # The folder is not "in use": a new run takes the lock at once (the dead run's workers hold no copy).

    fd = os.open(work / "out", os.O_RDONLY | os.O_DIRECTORY)
    try:
        lock = Lock(fd, f".werofi-{command}.lock", "lock")
        lock.acquire("still held")
        lock.release()
    finally:
        os.close(fd)
