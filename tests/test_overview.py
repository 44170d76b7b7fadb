from expansion.methods.registry import METHODS
from expansion.studies import table1
from expansion.studies.overview import CASES


def test_cases_name_registered_methods_and_are_table1_rows():
    # the overview runs live in the Table I folders, so make run reuses them (and the reverse)
    assert {m for m, _, _ in CASES} <= set(METHODS)
    rows = {(r["method"], r["n"], tuple(sorted(r["params"].items()))) for r in table1.rows()}
    assert all((m, n, tuple(sorted(p.items()))) in rows for m, n, p in CASES)
