"""`expansion warmup`: groups that share no compiled kernel, compiled side by side; the defaults by
default, every variant with --all."""
from expansion.studies import warmup


def test_the_groups_share_no_method_and_the_variants_wait_for_all():
    methods = [{c[0] for c in g} for g in warmup.groups()]
    assert all(not (a & b) for i, a in enumerate(methods) for b in methods[i + 1:])
    every = warmup.groups(all_variants=True)
    assert not any(c[2] for g in warmup.groups() for c in g)          # defaults only
    assert {c[2].get("viscosity") for g in every for c in g} >= {"zone"}
    # a variant compiles in its own method's group: no kernel in two processes
    for default, both in zip(warmup.groups(), every):
        assert {c[0] for c in both} - {c[0] for c in default} <= {"entropy"}


def test_warmup_compiles_every_group_in_two_processes(said):
    seconds = warmup.warmup(jobs=2)
    lines = said()
    assert seconds > 0 and len(lines) == sum(len(g) for g in warmup.groups())
    assert any(line.startswith("warmup: lagrange") for line in lines)
