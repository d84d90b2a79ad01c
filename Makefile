# The two commands a new user needs:
#   make demo   sets everything up and runs the whole loop at small scale on the twin
#   make test   sets everything up and runs the test suite
.PHONY: setup demo test bench lint clean

export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE ?= 1
# Several processes share 2 cores (trainer, Ray actors and learners): one OpenMP thread each avoids
# the spin-waiting that made small-tensor work 10-40x slower here.
export OMP_NUM_THREADS ?= 1
DEMO_DIR ?= outputs/demo

setup:
	@bash scripts/setup_venv.sh

demo: setup
	.venv/bin/python -m lerobot_uncgrasp.demo --output_dir=$(DEMO_DIR)

# Two workers: the suite is mostly single-threaded simulation and small-tensor work, and CI has 2 cores;
# the tests that start Ray share one worker (xdist_group "ray").
test: setup
	.venv/bin/python -m pytest tests -n 2 --dist loadgroup

bench: setup
	for b in benchmarks/bench_*.py; do .venv/bin/python $$b || exit 1; done

lint: setup
	.venv/bin/ruff check .

clean:
	rm -rf .venv outputs .pytest_cache
