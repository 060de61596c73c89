# energyaction — two commands do everything on a fresh Debian 12 machine:
#   make demo   runs the analytic composition demo (the bimanual main job is `energyaction demo`)
#   make test   installs what is missing, builds, and runs the C++ and Python tests
PYTHON    ?= python3
PIP       ?= $(PYTHON) -m pip
JOBS      ?= $(shell nproc)
CPP_BUILD ?= build/cpp-tests
SUDO      := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
SYS_PKGS  := cmake g++ make pkg-config libbullet-dev liburdfdom-dev libeigen3-dev \
             libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev \
             libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri libgtest-dev libtinyxml-dev ccache
TORCH_PIN ?= torch==2.13.0

.PHONY: all sysdeps pydeps install demo test test-cpp test-python bench bench-quick clean

all: install

sysdeps:
	@missing=$$(for p in $(SYS_PKGS); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages: $$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

pydeps:
	@$(PYTHON) -c "import torch" 2>/dev/null || $(PIP) install -q $(TORCH_PIN)
	@$(PIP) install -q "scikit-build-core>=0.9" "pybind11>=2.12" "numpy>=1.23" "matplotlib>=3.6" \
	  "h5py>=3.8" "gymnasium>=0.29" "tqdm>=4.60" "pytest>=7" "scipy>=1.10" "pybullet>=3.2"

# --no-build-isolation reuses the cached CMake build dir (build/<wheel_tag>) between installs.
install: sysdeps pydeps
	$(PIP) install --no-build-isolation --no-deps -q . -Cbuild.verbose=false
	@$(PYTHON) -c "import energyaction, sys; print('energyaction', energyaction.__version__, 'installed')"

# The main job: collect (cached) demos, pre-train, transfer to 3 bimanual tasks, evaluate, write runs/demo/.
demo: install
	$(PYTHON) -m energyaction.cli demo

test-cpp: sysdeps pydeps
	cmake -S . -B $(CPP_BUILD) -G Ninja -DEA_BUILD_TESTS=ON -DEA_BUILD_PYTHON=OFF -DCMAKE_BUILD_TYPE=Release
	cmake --build $(CPP_BUILD) -j $(JOBS)
	cd $(CPP_BUILD) && ctest --output-on-failure -j $(JOBS)

test-python: install
	cd tests/python && $(PYTHON) -m pytest -q -rs --durations=15 .

test: test-cpp test-python bench-quick

# Benchmarks import the installed package; EA_BENCH_DEV=1 uses python/ and build/dev/core (or
# ENERGYACTION_CORE_DIR) instead. bench-quick runs each one once with tiny sizes (part of `make test`).
bench: install
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PYTHON) $$b || exit 1; done

bench-quick: install
	@t0=$$(date +%s); for b in benchmarks/bench_*.py; do echo "== $$b (BENCH_QUICK=1)"; \
	  BENCH_QUICK=1 $(PYTHON) $$b || exit 1; done; echo "bench-quick: $$(( $$(date +%s) - t0 )) s"

clean:
	rm -rf build
