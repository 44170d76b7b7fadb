"""Results folders never cost a user a file: real folders in a temporary directory only."""
import json
import os

import pytest

from expansion.core import folders
from expansion.core.errors import InputError
from expansion.core.record import Record


def _results(folder, extra=()):
    Record({"t": [0.0, 1.0], "K": [0.0, 1.0]}, {"status": "ok"}).save(folder)
    for name in extra:
        (folder / name).write_text("x")
    folders.write_marker(folder)
    return folder


def test_a_folder_without_the_marker_is_refused_and_untouched(tmp_path):
    precious = tmp_path / "precious"
    (precious / "sub").mkdir(parents=True)
    (precious / "thesis.txt").write_text("years of work")
    with pytest.raises(InputError, match="not a results folder"):
        folders.check_out(precious)
    assert (precious / "thesis.txt").read_text() == "years of work" and (precious / "sub").is_dir()


def test_a_results_folder_with_a_file_it_does_not_list_is_refused(tmp_path):
    out = _results(tmp_path / "r")
    folders.check_out(out)                       # ours: may be replaced
    (out / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="did not write.*notes.txt"):
        folders.check_out(out)


def test_working_directory_home_and_their_parents_are_refused(tmp_path, monkeypatch):
    home, work = tmp_path / "home", tmp_path / "home" / "project"
    work.mkdir(parents=True)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(work)
    for target in (work, home, tmp_path, "."):
        with pytest.raises(InputError, match="working directory|home folder"):
            folders.check_out(os.path.abspath(target) if target == "." else target)
    folders.check_out(work / "results" / "r")    # below the working directory is fine


def test_replacement_renames_old_aside_then_removes_only_listed_files(tmp_path):
    out = _results(tmp_path / "r")
    new = _results(tmp_path / "new")
    (new / "history.csv").write_text("t,K\n0,2\n")
    assert folders.replace_folder(new, out) == []
    assert (out / "history.csv").read_text() == "t,K\n0,2\n" and not new.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["r"]     # nothing set aside is left


def test_a_file_added_during_the_run_is_kept_aside_and_named(tmp_path):
    out = _results(tmp_path / "r")
    new = _results(tmp_path / "new")
    (out / "added-meanwhile.txt").write_text("keep me")
    left = folders.replace_folder(new, out)
    assert len(left) == 1 and open(os.path.join(left[0], "added-meanwhile.txt")).read() == "keep me"


def test_a_failed_rename_in_leaves_the_old_results_on_disk(tmp_path, monkeypatch):
    out = _results(tmp_path / "r")
    new = _results(tmp_path / "new")
    calls = []
    real = os.replace

    def flaky(a, b):
        calls.append((a, b))
        if len(calls) == 2:
            raise OSError("disk full")
        return real(a, b)
    monkeypatch.setattr(folders.os, "replace", flaky)
    with pytest.raises(OSError):
        folders.replace_folder(new, out)
    kept = [p for p in tmp_path.rglob("history.csv")]
    assert any(p.parent.name == "results" for p in kept)   # the old result, renamed aside, intact
    assert new.exists()


def test_lock_refuses_a_second_holder_and_names_the_first(tmp_path):
    out = tmp_path / "r"
    with folders.OutputLock(out):
        with pytest.raises(InputError, match=f"in use by another run \\(pid {os.getpid()}"):
            with folders.OutputLock(out):
                pass
    assert not (tmp_path / ".r.lock").exists()           # released and removed
    with folders.OutputLock(out):                        # and free again
        pass


def test_stale_staging_folders_of_dead_processes_are_removed(tmp_path):
    out = tmp_path / "r"
    stale = tmp_path / ".r.stage-dead"
    stale.mkdir()
    (stale / folders.STAGE_MARKER).write_text(json.dumps(dict(tool="expansion", pid=2 ** 22 + 12345,
                                                              host=__import__("socket").gethostname())))
    foreign = tmp_path / ".r.stage-unmarked"
    foreign.mkdir()
    stage = folders.make_stage(out)
    assert not stale.exists() and foreign.exists() and stage.exists()


def test_parents_made_for_a_refused_run_are_removed(tmp_path):
    out = tmp_path / "a" / "b" / "r"
    made = folders.make_parents(out)
    assert [p.name for p in made] == ["a", "b"]
    folders.remove_if_empty(made)
    assert list(tmp_path.iterdir()) == []


def test_a_folder_holding_a_dump_or_an_analysis_output_is_not_replaced_by_a_run_that_drops_them(tmp_path):
    # `run spam --dump-every 5`, then ke_history.py, then a plain run into the same folder
    # replaced the dump and the analysis without a word
    out = _results(tmp_path / "r", extra=(folders.DUMP,))
    with pytest.raises(InputError, match="traj.lammpsdump.gz, which this run would not write again"):
        folders.check_out(out)
    folders.check_out(out, dump=folders.DUMP)             # a run that writes its dump again may replace it
    (out / "ke_history.csv").write_text("t,K,K_particles\n")
    folders.add_to_marker(out, "ke_history.csv")
    with pytest.raises(InputError, match="ke_history.csv"):
        folders.check_out(out, dump=folders.DUMP)         # the analysis would go: refused either way
    assert (out / "ke_history.csv").exists() and (out / folders.DUMP).exists()
    other = _results(tmp_path / "h", extra=(folders.DUMP,))
    with pytest.raises(InputError, match="traj.lammpsdump.gz"):
        folders.check_out(other, dump=folders.H5MD)       # an H5MD run does not write the text dump again


def test_a_dump_run_has_its_own_folder_and_a_replacement_is_said(tmp_path):
    import expansion
    from expansion import api
    from expansion.core.scene import Scene
    plain, dumped = Scene.table1(), Scene.table1().with_(dump_every=5.0, dump_format="lammps")
    assert api.default_out("spam", 32, plain, tmp_path) != api.default_out("spam", 32, dumped, tmp_path)
    assert api.default_out("spam", 32, dumped, tmp_path).name == "spam-n32-dump5"
    assert api.default_out("spam", 32, plain.with_(dump_every=5.0), tmp_path).name == "spam-n32-h5md5"   # the default
    scene = Scene.table1().with_(t_end=2.0)
    first = expansion.run("euler", 12, scene=scene, out=tmp_path / "e")
    assert "replaced" not in first.meta
    again = expansion.run("euler", 12, scene=scene, out=tmp_path / "e")
    assert again.meta["replaced"].startswith(str(tmp_path / "e")) and "written" in again.meta["replaced"]


@pytest.mark.lammps
def test_a_run_on_one_thread_is_reused_for_a_run_on_two(tmp_path):
    # threads decide how a run executes, not its numbers: table1 --jobs 2 runs particle rows on one
    # thread and must find them finished when asked with the default two
    import expansion
    from expansion import api
    from expansion.core.scene import Scene
    scene = Scene.table1().with_(t_end=6.0)
    expansion.run("spam", 16, scene=scene, out=tmp_path / "r", threads=1)
    assert api.finished(tmp_path / "r", "spam", scene) is not None
    assert api.finished(tmp_path / "r", "spam", scene, dt=0.1) is None     # physics settings still count


def test_table1_takes_an_unstable_row_of_the_same_code_as_finished(tmp_path, monkeypatch):
    # a deterministic run that went unstable repeats itself: Table I does not run it again (SPAM_M at
    # 512^2 costs minutes), but only with the same code, and only where asked
    import expansion
    from expansion import api
    from expansion.core import provenance
    from expansion.core.scene import Scene
    scene = Scene.table1().with_(t_end=30.0)
    rec = expansion.run("euler", 12, scene=scene, out=tmp_path / "r", eta=0.0)   # inviscid: fails at t = 5.8
    assert rec.meta["status"] == "unstable"
    assert api.finished(tmp_path / "r", "euler", scene, eta=0.0) is None
    assert api.finished(tmp_path / "r", "euler", scene, eta=0.0, statuses=("ok", "unstable")) is not None
    monkeypatch.setattr(provenance, "code_hash", lambda: "other code")
    assert api.finished(tmp_path / "r", "euler", scene, eta=0.0, stale=True, statuses=("ok", "unstable")) is None


@pytest.mark.lammps
def test_a_run_that_holds_more_than_asked_is_reused_not_replaced(tmp_path):
    # a folder holding a dump is never replaced by a run that would drop it; a study that
    # asks for the same run without a dump takes it as finished instead
    import expansion
    from expansion import api
    from expansion.core.scene import Scene
    plain = Scene.table1().with_(t_end=6.0)
    dumped = plain.with_(dump_every=2.0)
    expansion.run("spam", 16, scene=dumped, out=tmp_path / "d")
    assert api.finished(tmp_path / "d", "spam", plain) is not None          # holds more: reused
    expansion.run("spam", 16, scene=plain, out=tmp_path / "p")
    assert api.finished(tmp_path / "p", "spam", dumped) is None             # holds less: not a dumped run
