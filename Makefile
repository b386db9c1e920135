# compliant_arm: `make demo` runs the main job, `make test` runs every test and the linter.
# Both set the workspace up first (venv, pinned ROS 2 Jazzy wheels, colcon build); a second run skips
# what is already done. ROS traffic stays on loopback in a private network namespace where permitted.
SHELL := /bin/bash
IN_WORKSPACE := tools/isolated.sh bash -c
# A ROS domain of this run's own (unless the caller chose one), so parallel runs cannot cross-talk.
OWN_DOMAIN := export ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-$$((RANDOM % 200 + 1))}
PYTEST_ARGS ?=

.PHONY: all setup build test unit lint demo demo-mobile bench soak bags clean

all: test

setup:
	@tools/setup_workspace.sh

build: setup

lint: setup
	@. tools/env.sh && ruff check .

test: setup lint
	@$(IN_WORKSPACE) '. tools/env.sh && export ROS_DOMAIN_ID=$$((RANDOM % 200 + 1)) && \
	  python -m pytest -m "not soak" $(PYTEST_ARGS); rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests; that is a failure" >&2; exit 1; fi; exit $$rc'

unit: setup
	@. tools/env.sh && CA_UNIT_ONLY=1 python -m pytest -m "not soak and not integration" $(PYTEST_ARGS)

demo: setup
	@$(IN_WORKSPACE) '$(OWN_DOMAIN) && . tools/env.sh && python tools/demo.py $(DEMO_ARGS)'

demo-mobile: setup
	@$(IN_WORKSPACE) '$(OWN_DOMAIN) && . tools/env.sh && python tools/demo_mobile.py $(DEMO_ARGS)'

bench: setup
	@$(IN_WORKSPACE) '$(OWN_DOMAIN) && . tools/env.sh && python benchmarks/run_all.py $(BENCH_ARGS)'

soak: setup
	@$(IN_WORKSPACE) '$(OWN_DOMAIN) && . tools/env.sh && python benchmarks/soak.py $(SOAK_ARGS)'

bags: setup
	@$(IN_WORKSPACE) '$(OWN_DOMAIN) && . tools/env.sh && python bags/make_bags.py'

clean:
	rm -rf build install log
