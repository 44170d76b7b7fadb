# expansion: `make run` (the main job) and `make test` (the fast suite) each set themselves up.
PY      := .venv/bin/python
STAMP   := .venv/.installed
N       ?= 64

.PHONY: setup run test test-slow bench table1 figures clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)             ## SPAM at n = $(N), extrema beside the paper's
	.venv/bin/expansion run spam --n $(N) --compare

test: $(STAMP)            ## the fast suite (slow physics runs excluded)
	$(PY) -m pytest -q

test-slow: $(STAMP)       ## only the slow physics checks
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	.venv/bin/expansion bench

table1: $(STAMP)
	.venv/bin/expansion table1

figures: $(STAMP)
	.venv/bin/expansion figures

clean:
	rm -rf results .pytest_cache
