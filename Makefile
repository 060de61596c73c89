# energyaction — two commands do everything on a fresh Debian 12 machine:
#   make demo   the main job: collect, pre-train, transfer to 3 bimanual tasks, evaluate (energyaction demo)
#   make test   installs what is missing, builds, and runs the C++ and Python tests
PYTHON    ?= python3
PIP       ?= $(PYTHON) -m pip
JOBS      ?= $(shell nproc)
CPP_BUILD ?= build/cpp-tests
SUDO      := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
SYS_PKGS  := cmake g++ make pkg-config libbullet-dev liburdfdom-dev libeigen3-dev \
             libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev \
             libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri libgtest-dev libtinyxml-dev ccache \
             ninja-build python3-dev python3-venv
TORCH_PIN ?= torch==2.13.0

.PHONY: all sysdeps sysdeps-viewer pydeps install venv demo test test-cpp test-python test-fuzz test-asan bench bench-quick clean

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
	  "h5py>=3.8" "gymnasium>=0.29" "tqdm>=4.60" "pytest>=7" "scipy>=1.10" "pybullet>=3.2" "hypothesis>=6.80"
	@$(PIP) install -q "imageio>=2.28" "imageio-ffmpeg>=0.4.9" "viser>=1.0" "nbclient>=0.9" "nbformat>=5.9" \
	  "ipykernel>=6"
	@# Ray (the optional .[ray] extra, experiment --backend ray); its requirements do not include torch.
	@$(PYTHON) -c "import ray" 2>/dev/null || $(PIP) install -q "ray>=2.9"

# Headless browser for the viewer's page test (tests/python/test_viewer_browser.py); gdb for the
# hang watchdog's native stacks (tests/python/scripts/hang_watchdog.py).
VIEWER_SYS_PKGS := chromium gdb
sysdeps-viewer:
	@missing=$$(for p in $(VIEWER_SYS_PKGS); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages: $$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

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

# The Python tests run once, against the package installed the way the README tells users to:
# a fresh venv, the CPU torch, then a plain `pip install .` (build isolation on; the build folder
# build/<wheel_tag> is reused between installs). pytest runs from a folder outside the source
# tree, so the tests see only what the install put into the venv: a missing install step fails.
VENV ?= build/venv
venv: sysdeps
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	@$(VENV)/bin/python -c "import torch" 2>/dev/null || $(VENV)/bin/pip install -q $(TORCH_PIN)
	$(VENV)/bin/pip install -q ".[test,bench,tensorboard,export,ray]"
	@cd / && env -u ENERGYACTION_CORE_DIR -u PYTHONPATH $(abspath $(VENV))/bin/python -c \
	  "import energyaction, sys; p = energyaction.__file__; assert p.startswith(sys.prefix), p; print('energyaction', energyaction.__version__, 'in', sys.prefix)"

test-python: venv sysdeps-viewer
	@run=$$(mktemp -d) && cd $$run && env -u ENERGYACTION_CORE_DIR -u PYTHONPATH \
	  $(abspath $(VENV))/bin/python -m pytest -q -rs --durations=15 -p no:cacheprovider \
	  -c $(CURDIR)/pyproject.toml --rootdir $(CURDIR) $(CURDIR)/tests/python; rc=$$?; rm -rf $$run; exit $$rc

# Fuzz tier (hypothesis over the bindings and file readers, one subprocess per target; ~2 min).
FUZZ_EXAMPLES ?= 40
test-fuzz: venv
	cd tests/fuzz && env -u ENERGYACTION_CORE_DIR -u PYTHONPATH FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) \
	  $(abspath $(VENV))/bin/python -m pytest -q -rs --durations=10 -p no:cacheprovider test_fuzz.py

# The C++ tests under AddressSanitizer + UndefinedBehaviorSanitizer, LeakSanitizer on (leaks of
# every scene/renderer/network a test creates and destroys fail that test at exit), in their own
# build folder at -O1. About 8 min of build on 2 cores from scratch, 1 min of tests.
ASAN_BUILD ?= build/cpp-asan
SANITIZE   := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
test-asan: sysdeps
	cmake -S . -B $(ASAN_BUILD) -G Ninja -DEA_BUILD_TESTS=ON -DEA_BUILD_PYTHON=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_CXX_FLAGS="$(SANITIZE)" \
	  -DCMAKE_EXE_LINKER_FLAGS="$(SANITIZE)" -DCMAKE_SHARED_LINKER_FLAGS="$(SANITIZE)"
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --output-on-failure -j $(JOBS)

test: test-cpp test-python test-fuzz bench-quick test-asan

# Benchmarks import the installed package; EA_BENCH_DEV=1 uses python/ and build/dev/core (or
# ENERGYACTION_CORE_DIR) instead. bench-quick runs each one once with tiny sizes (part of `make test`).
bench: install
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PYTHON) $$b || exit 1; done

bench-quick: venv
	@t0=$$(date +%s); for b in benchmarks/bench_*.py; do echo "== $$b (BENCH_QUICK=1)"; \
	  env -u ENERGYACTION_CORE_DIR -u PYTHONPATH BENCH_QUICK=1 $(abspath $(VENV))/bin/python $$b || exit 1; done; echo "bench-quick: $$(( $$(date +%s) - t0 )) s"

clean:
	rm -rf build
