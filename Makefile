# quadfield: `make demo` reproduces the report into out/, `make test` runs the whole suite.
# Both create .venv and install everything they need on first use. `make clean` removes the
# outputs and this checkout's kernel cache (other checkouts' are left).

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
export MPLBACKEND := Agg
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: setup headless-gl demo test lint bench fuzz clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "quadfield needs Python >= 3.11, found " + sys.version.split()[0])'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# After installing, compile every loop the commands fly into the kernel cache (two processes;
# a stamp in the cache folder makes it a no-op until the source, numba or Python change).
setup: $(STAMP) headless-gl
	@$(PY) -m quadfield.sim.warmup || echo "warning: the kernel cache is not filled: the first runs compile"

# Headless OpenGL for `quadfield video` (MuJoCo's offscreen renderer through EGL; Mesa renders
# in software where there is no GPU): the Debian libraries, installed with apt-get only when
# missing and only as root; otherwise what to install is printed. Nothing to do without dpkg.
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri
headless-gl:
	@if ! command -v dpkg >/dev/null 2>&1 || dpkg -s $(GL_PACKAGES) >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		echo "installing $(GL_PACKAGES) (headless OpenGL for quadfield video)"; \
		export DEBIAN_FRONTEND=noninteractive; \
		apt-get install -y -qq --no-install-recommends $(GL_PACKAGES) >/dev/null 2>&1 \
			|| { apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends $(GL_PACKAGES) >/dev/null; } \
			|| echo "warning: could not install $(GL_PACKAGES): quadfield video needs them"; \
	else \
		echo "note: quadfield video needs the Debian packages $(GL_PACKAGES): apt-get install $(GL_PACKAGES)"; \
	fi

demo: setup
	$(VENV)/bin/quadfield paper --out out/paper --force
	$(VENV)/bin/quadfield run report-sim1 --out out/report-sim1 --force

test: setup
	$(PY) -m pytest -n 2 --dist loadfile -q

lint: $(STAMP)
	$(VENV)/bin/ruff format --check src tests benchmarks
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/mypy

bench: setup
	$(PY) benchmarks/run.py

# Physical vehicles: rotor-level against ideal-input runs (benchmarks/rotors.py, about 3 min) and
# the forest claim over 100 seeds on report-physical, auto and straight attraction (forest.py).
.PHONY: bench-vehicles
bench-vehicles: setup
	$(PY) benchmarks/rotors.py
	$(PY) benchmarks/forest.py --attraction auto --attraction straight

# Sweeps: vehicle-steps/s of the batch engine at 1, 100 and 10 000 runs, one against two
# workers, and the peak memory of a 100 000-run metrics-only sweep (benchmarks/sweep.py).
.PHONY: bench-sweep
bench-sweep: setup
	$(PY) benchmarks/sweep.py

# The hostile-input campaign: 10 000 generated cases through the API and the command line,
# counts per class and outcome (writes benchmarks/results/fuzz.json; exit 1 on any failure).
fuzz: setup
	$(PY) benchmarks/fuzz.py --count 10000

clean:
	rm -rf out .pytest_cache .ruff_cache .mypy_cache
	find src -name "*.nbi" -delete -o -name "*.nbc" -delete
	@folder="$$($(if $(wildcard $(PY)),$(PY),$(PYTHON)) src/quadfield/_jit_cache.py --checkout-folder)" \
		&& [ -n "$$folder" ] && echo "rm -rf $$folder" && rm -rf "$$folder"
