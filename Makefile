# The project's two commands (README): `make demo` and `make test`. Both set up from nothing.
SHELL := /bin/bash
ENV := source ros2_ws/env.sh
PYTEST_ARGS ?=

.PHONY: setup test demo study benchmarks clean

setup:
	bash scripts/setup.sh

test: setup
	$(ENV) && python -m pytest $(PYTEST_ARGS)

demo: setup
	$(ENV) && bash scripts/demo.sh

study: setup
	$(ENV) && bash scripts/study.sh

benchmarks: setup
	$(ENV) && for b in benchmarks/bench_*.py; do python "$$b" || exit 1; done

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
