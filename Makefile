# rockbounce: two commands on a fresh Debian 12 machine — `make demo` and `make test`.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.installed
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
DEMO_DIR ?= demo-output

.PHONY: setup test demo docs clean-demo

# Idempotent: installs yade (Debian) when missing, python3-venv when needed, the venv and the package.
setup: $(STAMP)
	@command -v yade >/dev/null || { $(SUDO) apt-get update && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y yade; }
	@yade --version >/dev/null

# The package compiles one C extension (the surrogate's kernels): a C compiler and Python's headers.
# PlatRock (the [platrock] extra, in the test suite) needs Debian's libgdal-dev and GDAL's Python
# bindings of the same version, built against the numpy already installed (else 3-D terrains fail
# on osgeo._gdal_array), and a C++ compiler for them.
$(STAMP): pyproject.toml setup.py rockbounce/surrogate/_kernels.c
	@python3 -m venv --help >/dev/null 2>&1 && python3 -c "import ensurepip" 2>/dev/null || { $(SUDO) apt-get update && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y python3-venv; }
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	@command -v gcc >/dev/null || { $(SUDO) apt-get update && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y gcc libc6-dev; }
	@$(PY) -c "import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()['include'], 'Python.h')))" \
		|| { $(SUDO) apt-get update && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y python3-dev; }
	@command -v gdal-config >/dev/null && command -v g++ >/dev/null || { $(SUDO) apt-get update && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y libgdal-dev g++; }
	$(PIP) install --quiet --upgrade pip setuptools wheel
	$(PIP) install --quiet -e '.[test,platrock]'
	@$(PY) -c "from osgeo import gdal_array" 2>/dev/null \
		|| $(PIP) install --quiet --no-build-isolation --force-reinstall --no-deps "gdal[numpy]==$$(gdal-config --version)"
	$(PIP) check
	@touch $(STAMP)

test: setup
	$(VENV)/bin/ruff check rockbounce tests benchmarks docs
	$(VENV)/bin/ruff format --check rockbounce tests benchmarks docs
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q

# A small real campaign at the default fidelity, a surrogate trained on it, a prediction.
demo: setup
	$(PY) -m rockbounce.demo --out $(DEMO_DIR)

# The research pages of docs/ and the README's tables, from benchmarks/results/*.json.
docs: setup
	$(PY) docs/build.py

clean-demo:
	rm -rf $(DEMO_DIR)
