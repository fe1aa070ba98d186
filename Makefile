# The two commands of README.md: `make demo` and `make test`. Both set up first.
.PHONY: setup test demo bench clean
PY := .venv/bin/python
RUN := scripts/ros-env.sh

setup:
	@bash scripts/setup.sh

test: setup
	@$(RUN) $(PY) -m pytest $(PYTEST_ARGS)

demo: setup
	@$(RUN) .venv/bin/morphoarms demo

bench: setup
	@$(RUN) $(PY) benchmarks/run_all.py $(BENCH_ARGS)

clean:
	rm -rf .venv build install log .pytest_cache .hypothesis *.egg-info out
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
