"""Which runs carry the paper's Table I row: those of its protocol, whatever the scene's name."""
import pytest

from expansion.core.reference import paper_comparison
from expansion.core.scene import Scene

OURS = dict(t_max=20.0, K_max=100.0, t_min=None, K_min=None)


def test_the_paper_row_and_our_differences_for_a_run_of_the_papers_protocol():
    for scene in (Scene.table1(), Scene(name="bench", k_every=1)):     # any name, the same protocol
        got = paper_comparison("spam", 32, scene, OURS)
        assert got["t_max"] == 19.9 and got["diff_t_max"] == pytest.approx((20.0 - 19.9) / 19.9)
        assert got["diff_t_min"] is None            # an extremum not confirmed has no difference


def test_no_paper_row_for_another_protocol_or_a_size_the_paper_lacks():
    assert paper_comparison("spam", 32, Scene.table1().with_(t_end=60.0), OURS) is None   # stops at a time
    assert paper_comparison("spam", 32, Scene.free_expansion(), OURS) is None            # another problem
    assert paper_comparison("spam", 128, Scene.table1(), OURS) is None                   # not in the paper
