# expansion: `make run` (the main job) and `make test` (the fast suite) each set themselves up.
PY      := .venv/bin/python
STAMP   := .venv/.installed

.PHONY: setup run test test-slow bench benchmarks table1 figures docs clean

setup: $(STAMP)

# Bytecode for the package and every library, on both cores (pip's own pass is serial: 37 s against
# 21 + 12 here); with PYTHONDONTWRITEBYTECODE set, a process would otherwise compile every module it
# imports. The numba kernels in groups, two processes side by side (docs/decisions.md).
$(STAMP): pyproject.toml setup.py
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install --quiet --no-compile --upgrade pip
	$(PY) -m pip install --quiet --no-compile -e '.[test,bench]'
	$(PY) -m compileall -q -j 0 src $$($(PY) -c "import sysconfig; print(sysconfig.get_paths()['purelib'])") >/dev/null
	.venv/bin/expansion warmup           # compile the numba kernels once, into their on-disk cache
	touch $(STAMP)

run: $(STAMP)             ## every method at a modest size, beside the paper, one K(t) plot
	.venv/bin/expansion overview

test: $(STAMP)            ## the fast suite (slow physics runs excluded)
	$(PY) -m pytest -q

test-slow: $(STAMP)       ## only the slow physics checks
	$(PY) -m pytest -q -m slow

bench: $(STAMP)           ## run time against error, every method -> results/bench/BENCH.md (reuses finished runs)
	.venv/bin/expansion bench

# The developers' timing suite (asv, benchmarks/): a step against plain lmp, the kernels, the trajectory,
# the cluster; its results per commit in benchmarks/results/, docs/performance.md from them (about an hour).
benchmarks: $(STAMP)      ## the timing suite on this commit -> benchmarks/results/, docs/performance.md
	cd benchmarks && ../.venv/bin/asv machine --yes
	cd benchmarks && ../.venv/bin/asv run --python=same --set-commit-hash $$(git rev-parse HEAD) $(ASV_ARGS)
	$(PY) benchmarks/report.py

table1: $(STAMP)          ## every Table I row (about 4 minutes on two cores from nothing; finished rows are reused)
	.venv/bin/expansion table1

figures: $(STAMP)         ## the paper's figures and results/REPORT.md (after table1 for the convergence plot)
	.venv/bin/expansion figures

docs: $(STAMP)            ## copy the generated result pages (table1, verify, bench, stress) into docs/
	.venv/bin/expansion docs

clean:                    ## the test cache only: results/ holds runs (and maybe your files); remove what you want by hand
	rm -rf .pytest_cache
