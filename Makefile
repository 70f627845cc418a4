# The README's two commands: `make demo` and `make test`. Both create the
# virtual environment on first use (Python 3.11 and make are all they need).
PYTHON ?= python3.11
VENV   ?= .venv
PY      = $(VENV)/bin/python
ML      = $(VENV)/bin/meshlevel
STAMP   = $(VENV)/.installed

.PHONY: demo test bench env clean sample-data

env: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

sample-data: $(STAMP)
	$(PY) sample_data/make_sample_data.py

demo: $(STAMP)
	mkdir -p demo_out
	$(ML) info sample_data/sphere_pattern.ply
	$(ML) smooth sample_data/sphere_pattern.ply demo_out/sphere_beltrami.ply \
	    --field pattern --flow beltrami --beta 10 --time 0.002 --report demo_out/sphere_beltrami.json
	$(ML) smooth sample_data/sphere_pattern.ply demo_out/sphere_heat.ply \
	    --field pattern --flow heat --time 0.002 --report demo_out/sphere_heat.json
	$(ML) compare demo_out/sphere_heat.ply demo_out/sphere_beltrami.ply --field pattern
	$(ML) smooth sample_data/torus_image.vtk demo_out/torus_tv.vtk \
	    --field image --flow tv --epsilon 0.05 --time 0.01 --report demo_out/torus_tv.json
	$(ML) smooth sample_data/grid_biased.ply demo_out/grid_biased_heat.ply --field image --time 0.002
	$(ML) smooth sample_data/grid_symmetric.ply demo_out/grid_symmetric_heat.ply --field image --time 0.002
	@echo "demo outputs and reports are in demo_out/"

test: $(STAMP)
	$(PY) -m pytest -n 2 tests

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) demo_out .pytest_cache
