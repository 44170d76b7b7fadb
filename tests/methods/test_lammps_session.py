"""The LAMMPS session's in-run hook: samples taken inside a run are those a run ending there gives."""
import numpy as np
import pytest

import expansion
from expansion.core import diagnostics as dg
from expansion.core.problem import Problem
from expansion.core.scene import Scene
from expansion.methods import spam
from expansion.methods.spam_m import fix as spam_m

pytestmark = pytest.mark.lammps
N = 16


def _open(method, workdir, hooked, scene=None):
    """A session of ``method`` at n = 16 with the default params (the fix is kept alive with it)."""
    problem, scene = Problem(N), scene or Scene.table1()
    params = expansion.api.get(method).Params()
    opened = (spam if method == "spam" else spam_m).open_session(problem, scene, params, workdir, hooked=hooked)
    return opened[0], opened


@pytest.mark.parametrize("method", ["spam", "spam_m"])
def test_samples_taken_inside_one_run_equal_those_read_between_runs(method, tmp_path):
    """The run's history (K at every sample) against a session stepped one sample at a time and read
    between runs, where LAMMPS's own velocities and energy are final: equal to the last bit. Inside a
    run LAMMPS holds half-step velocities and its equal-style variables return the last thermo
    output, so a sampler that read those would fail here."""
    problem = Problem(N)
    L, h = problem.box("particles"), problem.h
    rec = expansion.run(method, N, scene=Scene.table1().with_(k_every=1), save=False)
    assert rec.meta["status"] == "ok" and rec.meta["min_confirmed"]
    assert rec.meta["lammps_runs"] == 1     # every sample inside one LAMMPS run
    every = rec.meta["sample_every_steps"]
    session, _keep = _open(method, tmp_path, hooked=False)
    K, Kp, U = [], [], []
    with session:
        for k in range(len(rec["t"])):
            if k:
                session.run(every)
            x, v = session.local_positions(), session.local_velocities()[:, :2]
            K.append(dg.hydrodynamic_ke_particles(x, v, L, h))
            Kp.append(dg.particle_ke(v))
            U.append(session.internal_energy())
        assert session.runs == len(rec["t"]) - 1
    np.testing.assert_array_equal(rec["K"], K)
    np.testing.assert_array_equal(rec["K_particles"], Kp)
    np.testing.assert_array_equal(rec["U"], U)


def test_the_hook_ends_a_run_where_it_asks_and_the_next_run_goes_on(tmp_path):
    session, _keep = _open("spam", tmp_path, hooked=True)
    every, seen = session.hook_every, []

    def on_step(step):
        seen.append(step)
        return step == 3 * every

    session.on_step = on_step
    with session:
        session.run(10 * every)
        assert session.step == 3 * every and seen == [every, 2 * every, 3 * every]
        session.run(2 * every)      # its set-up at step 3 every is not a new sample
        assert session.step == 5 * every and seen[3:] == [4 * every, 5 * every]


def test_an_error_in_the_hook_ends_the_run_and_is_raised_after_it(tmp_path):
    session, _keep = _open("spam", tmp_path, hooked=True)
    every = session.hook_every

    def on_step(step):
        if step == 2 * every:
            raise ArithmeticError("from the hook")
        return False

    session.on_step = on_step
    with session:
        with pytest.raises(ArithmeticError, match="from the hook"):
            session.run(10 * every)
        assert session.step == 2 * every


def test_an_error_in_a_python_fix_ends_the_run_at_the_next_sample_and_is_raised(monkeypatch):
    """A Python fix's error inside LAMMPS is the bug it is: raised, not an instability, and the run
    does not go on to its end with a fix that does nothing."""
    from expansion.methods.lammps.sampling import sample_steps
    steps, advance = [], spam_m.MonaghanFix._advance
    callback = spam_m.MonaghanFix.callback

    def failing(self, step, nlocal, f):
        if step >= 20:
            raise ZeroDivisionError("in the fix")
        return advance(self, step, nlocal, f)

    def counted(self, caller, step, *rest):
        steps.append(step)
        return callback(self, caller, step, *rest)

    monkeypatch.setattr(spam_m.MonaghanFix, "_advance", failing)
    monkeypatch.setattr(spam_m.MonaghanFix, "callback", counted)
    with pytest.raises(ZeroDivisionError, match="in the fix"):
        expansion.run("spam_m", N, save=False)
    every = sample_steps(Scene.table1(), Problem(N).box("particles"), spam_m.Params().dt)
    assert max(steps) == -(-20 // every) * every    # the first sample step at or after the failure


def _deck_defaults(deck: str) -> dict:
    """The ``variable NAME index VALUE`` defaults of a deck, as text."""
    from expansion.core.resources import decks
    DECKS = decks()
    out = {}
    for line in (DECKS / deck).read_text().splitlines():
        parts = line.split("#")[0].split()
        if len(parts) >= 4 and parts[0] == "variable" and parts[2] == "index":
            out[parts[1]] = parts[3]
    return out


def test_the_decks_defaults_are_the_pythons():
    # one definition of every deck default; a plain-lmp run and a driver run agree
    from expansion.core.problem import Problem
    from expansion.methods import spam
    from expansion.methods.spam_m import fix as spam_m_fix
    d, m = _deck_defaults("in.spam"), _deck_defaults("in.spam_m")
    assert float(d["dt"]) == spam.Params().dt and float(m["dt"]) == spam_m_fix.Params().dt
    assert float(d["h"]) == Problem(16).h == float(m["h"])
    assert d["pair"] == spam.Params().pair_style and int(d["table_n"]) == spam.Params().table_n
    assert int(d["threads"]) == spam.Params().threads
    assert float(m["skin"]) == spam_m_fix.Params().skin
