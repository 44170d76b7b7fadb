from expansion.methods.registry import METHODS
from expansion.studies import table1
from expansion.studies.overview import cases


def test_cases_are_every_built_in_series_and_table1_rows():
    # the overview runs live in the Table I folders, so make run reuses them (and the reverse)
    got = cases()
    assert {m for m, _, _ in got} == set(METHODS)
    assert [(m, p) for m, _, p in got] == [(m.name, dict(p)) for m in METHODS.values() for p in m.series]
    rows = {(r["method"], r["n"], tuple(sorted(r["params"].items()))) for r in table1.rows()}
    assert all((m, n, tuple(sorted(p.items()))) in rows for m, n, p in got)
