"""`expansion verify` and the double shock tube's bench front: the pages are computed from the runs
beside them (a small ladder here; `expansion verify` runs the whole one)."""
import csv
import math

import pytest

from expansion.cli import main
from expansion.studies import verify
from expansion.studies.bench import advise, riemann


def test_the_ladder_covers_every_method_and_the_quick_subset_is_a_subset():
    full, quick = verify.rows("riemann"), verify.rows("riemann", quick=True)
    assert {(r["method"], r["n"]) for r in quick} < {(r["method"], r["n"]) for r in full}
    assert max(r["n"] for r in full if r["layout"] == "grid") == 256
    assert max(r["n"] for r in full if r["layout"] == "particles") >= 128
    assert {r["n"] for r in verify.rows("free-expansion")} == {64, 128}


def test_orders_are_the_slopes_between_and_over_the_sizes():
    o = verify.orders([(32, 0.04), (64, 0.02), (128, 0.01)])
    assert o["steps"] == pytest.approx([1.0, 1.0]) and o["fit"] == pytest.approx(1.0)
    assert verify.orders([(32, 0.1), (64, None)])["fit"] is None


def test_the_riemann_page_from_a_small_ladder(tmp_path, monkeypatch):
    small = [r for r in verify.rows("riemann", methods=("euler", "fv")) if r["n"] <= 64]
    monkeypatch.setattr(verify, "rows", lambda scene, quick=False, methods=(): [dict(r) for r in small])
    path = verify.run_verify(root=str(tmp_path), scene="riemann", jobs=1)
    text = path.read_text()
    assert "| Euler(0.05) | 64^2 | ok |" in text and "| fv | L1_rho |" in text and "width / h" in text
    assert (tmp_path / "verify" / "riemann.png").exists()
    got = {(r["method"], int(r["n"])): r for r in csv.DictReader(open(tmp_path / "verify" / "riemann.csv"))}
    assert float(got["fv", 64]["L1_rho"]) < float(got["fv", 32]["L1_rho"])   # the page's numbers are the runs'


def test_the_free_expansion_page_reports_each_vacuum_treatment(tmp_path, monkeypatch):
    small = [r for r in verify.rows("free-expansion", methods=("euler", "lagrange")) if r["n"] == 64]
    monkeypatch.setattr(verify, "rows", lambda scene, quick=False, methods=(): [dict(r) for r in small])
    text = verify.run_verify(root=str(tmp_path), scene="free-expansion", jobs=2).read_text()
    assert "2 of 2 runs ok" in text and "at least 0.7 ln 4 in 2 of them" in text and "at most 5e-3 in 2" in text
    rows = {r["method"]: r for r in csv.DictReader(open(tmp_path / "verify" / "free_expansion.csv"))}
    assert float(rows["Euler(0.05)"]["floor_mass_over_M"]) == pytest.approx(0.003, rel=1e-9)   # 1e-3 over 3/4 of the box
    assert float(rows["Lagrange"]["moved_over_E0"]) > 0 and float(rows["Euler(0.05)"]["moved_over_E0"]) > 0
    for r in rows.values():
        assert 1.0 < float(r["front_speed"]) < 2.0       # the 1% point's exact speed is 1.7 c0


def test_the_riemann_front_and_advise(tmp_path, capsys):
    rows = riemann.run_riemann_front(root=str(tmp_path), quick=True, methods=("fv", "lagrange"))
    assert {r["method"] for r in rows} == {"fv", "lagrange"} and all(r["status"] == "ok" for r in rows)
    assert all(math.isfinite(r["L1_rho"]) for r in rows)
    back = riemann.read_rows(tmp_path / "bench" / "riemann.csv")
    assert [r["L1_rho"] for r in back] == pytest.approx([r["L1_rho"] for r in rows])
    best = min((r for r in rows if r["L1_rho"] <= 0.05), key=lambda r: r["wall_s"])
    text = advise.advise(str(tmp_path), 0.05, scene="riemann")
    assert f"--n {best['n']}" in text and "L1_rho error <= 0.05" in text
    assert main(["advise", "--scene", "riemann", "--error", "0.02", "--quantity", "history", "--root", str(tmp_path)]) == 2
