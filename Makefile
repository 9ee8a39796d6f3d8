# The only set-up a new machine needs: `make demo` and `make test`.
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast lint typecheck bench paper clean chromium gl

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,viz,dask]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/fingerplan demo

# Everything: ruff, mypy and every test (about 6 minutes on 2 cores).
test: $(STAMP) chromium gl
	$(VENV)/bin/ruff check .
	$(PY) tools/typecheck.py
	$(PY) -m pytest -q

# The inner loop: every test not marked slow (under a minute on 2 cores).
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

# The report's browser test needs Chromium: install Debian's when it is missing (as root,
# or through sudo when that is available); otherwise say so and let that test fail clearly.
chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then sudo=; \
	  elif command -v sudo >/dev/null 2>&1; then sudo=sudo; \
	  else echo "chromium is missing and cannot be installed without root or sudo:" \
	    "the browser test will fail; run: apt-get install -y chromium" >&2; exit 0; fi; \
	  $$sudo apt-get update && $$sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; }

# MuJoCo renders grasp frames offscreen through EGL (Mesa's software rasteriser when there
# is no GPU), or else OSMesa: install Debian's libraries when EGL's Mesa driver is missing.
gl:
	@ldconfig -p | grep -q 'libEGL_mesa\.so' || { \
	  if [ "$$(id -u)" = 0 ]; then sudo=; \
	  elif command -v sudo >/dev/null 2>&1; then sudo=sudo; \
	  else echo "EGL (Mesa) is missing and cannot be installed without root or sudo:" \
	    "frame strips are skipped; run: apt-get install -y libegl1 libegl-mesa0" \
	    "libgl1-mesa-dri libgbm1 libosmesa6" >&2; exit 0; fi; \
	  $$sudo apt-get update && $$sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y \
	    libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libosmesa6; }

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) tools/typecheck.py

typecheck: $(STAMP)
	$(PY) tools/typecheck.py

bench: $(STAMP)
	cd experiments && ../$(PY) bench_configs.py && ../$(PY) bench_quality.py && \
	  ../$(PY) bench_grasps.py && ../$(PY) bench_part.py

paper: $(STAMP)
	$(PY) experiments/paper.py

clean:
	rm -rf $(VENV) build *.egg-info fingerplan-demo
