# shiplift developer targets. `make test` and `make demo` set up .venv themselves.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
SHELL  := /bin/bash
.SHELLFLAGS := -o pipefail -c
# pip prints a warning per missing local index folder on this kind of machine; drop those lines
QUIET  := 2>&1 | { grep -v "^WARNING: Location" || true; }

.PHONY: setup test demo bench lint clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@# open3d needs the system library libusb-1.0; install it when missing and we are root.
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing libusb-1.0-0 (needed by open3d)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	  else echo "warning: libusb-1.0 missing and not root: open3d may fail to import (apt-get install libusb-1.0-0)"; fi; \
	fi
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip $(QUIET)
	@# The CPU build of torch lies on local disk; a bare `torch` would pull a multi-GB CUDA build.
	$(PY) -m pip install -q torch==2.13.0 $(QUIET)
	$(PY) -m pip install -q -e '.[all,dev]' $(QUIET)
	@touch $(STAMP)

test: setup
	$(PY) -m pytest

demo: setup
	$(VENV)/bin/shiplift run-demo --out out/demo

bench: setup
	@# the anchors are optional: a benchmark says so when one is missing
	-$(PY) -m pip install -q -e '.[bench]' $(QUIET)
	@for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

lint: setup
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) out build *.egg-info
