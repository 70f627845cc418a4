# The README's two commands: `make demo` and `make test`. Both create the
# virtual environment on first use (Python 3.11 and make are all they need).
PYTHON ?= python3.11
VENV   ?= .venv
PY      = $(VENV)/bin/python
ML      = $(VENV)/bin/meshlevel
STAMP   = $(VENV)/.installed

.PHONY: demo test test-kernels test-fallback lint bench env clean sample-data experiments

# The tests the fallback pass runs again with MESHLEVEL_NO_KERNELS=1: the ones that check exact or
# reference answers through code with a compiled path (operators, implicit, convert). Tests marked
# needs_kernels compare kernel against fallback and are deselected there.
FALLBACK_TESTS = tests/test_operators.py tests/test_heat_sphere.py tests/test_flows.py tests/test_implicit.py \
                 tests/test_stencil.py tests/test_convert.py tests/test_distance.py tests/test_sign.py \
                 tests/test_grid.py tests/test_extract.py tests/test_marching_cubes.py tests/test_knot.py

env: $(STAMP)

# the C kernels are built by the (editable) install: rebuild when one changes
$(STAMP): pyproject.toml setup.py $(wildcard meshlevel/*.[ch] meshlevel/*/*.[ch])
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,render,distributed,lint]'
	@# byte-compiled once here: with PYTHONDONTWRITEBYTECODE set, every run would compile the sources again
	$(PY) -m compileall -q meshlevel meshlevel_cli > /dev/null
	touch $(STAMP)

sample-data: $(STAMP)
	$(PY) sample_data/make_sample_data.py

demo: $(STAMP)
	mkdir -p demo_out
	$(ML) info sample_data/sphere_pattern.ply
	@echo "== sphere: piecewise-constant pattern + noise; heat blurs the borders, Beltrami and TV keep them"
	$(ML) smooth sample_data/sphere_pattern.ply demo_out/sphere_heat.ply \
	    --field pattern --flow heat --time 0.001 --report demo_out/sphere_heat.json
	$(ML) smooth sample_data/sphere_pattern.ply demo_out/sphere_beltrami.ply \
	    --field pattern --flow beltrami --beta 3 --time 0.1 --report demo_out/sphere_beltrami.json
	$(ML) smooth sample_data/sphere_pattern.ply demo_out/sphere_tv.ply \
	    --field pattern --flow tv --epsilon 0.05 --time 0.005 --report demo_out/sphere_tv.json
	@for f in heat beltrami tv; do echo "-- $$f against the noise-free pattern:"; \
	    $(ML) compare sample_data/sphere_pattern.ply demo_out/sphere_$$f.ply --field clean --field-b pattern; done
	@echo "== torus (VTK): scalar image with TV, colours with coupled Beltrami, a tangent vector field with heat"
	$(ML) smooth sample_data/torus_image.vtk demo_out/torus_tv.vtk \
	    --field image --flow tv --epsilon 0.05 --time 0.005 --report demo_out/torus_tv.json
	$(ML) smooth sample_data/torus_image.vtk demo_out/torus_rgb.ply \
	    --field rgb --flow beltrami --beta 3 --time 0.05 --report demo_out/torus_rgb.json
	$(ML) smooth sample_data/torus_image.vtk demo_out/torus_flow.npy --field flow --fwhm 0.2
	@echo "== flat grid, two meshings of the same image (thesis 5.2.3): the parametric operator sees the bias"
	$(ML) smooth sample_data/grid_biased.ply demo_out/grid_biased_heat.ply --field image --time 0.002 --operator parametric
	$(ML) smooth sample_data/grid_symmetric.ply demo_out/grid_symmetric_heat.ply --field image --time 0.002 --operator parametric
	$(ML) compare demo_out/grid_biased_heat.ply demo_out/grid_symmetric_heat.ply --field image
	@echo "== the same sphere as a level set: convert (transfer error), and both backends side by side"
	$(ML) convert sample_data/sphere_pattern.ply demo_out/sphere.npz --field clean --report demo_out/sphere_convert.json
	$(ML) convert demo_out/sphere.npz demo_out/sphere_marching_cubes.ply --interp cubic
	$(ML) smooth sample_data/sphere_pattern.ply demo_out/sphere_heat_both.ply --field clean --time 0.001 \
	    --backend both --report demo_out/sphere_heat_both.json
	@echo "demo outputs and JSON reports are in demo_out/"

# make test: every test with the kernels required (a kernel that does not build or import fails the
# run), then the fallback pass without them. CI (CI=true, .ci/run) also turns skips into failures.
# Both passes run even when the first fails; the target fails if either did.
TEST_KERNELS  = MESHLEVEL_REQUIRE_KERNELS=1 $(PY) -m pytest -n 2 --durations=15 tests
TEST_FALLBACK = MESHLEVEL_NO_KERNELS=1 $(PY) -m pytest -n 2 -m "not needs_kernels" $(FALLBACK_TESTS)

test: export MESHLEVEL_REQUIRE_KERNELS = 1
test: $(STAMP)
	@status=0; \
	echo '$(TEST_KERNELS)'; $(TEST_KERNELS) || status=1; \
	echo '$(TEST_FALLBACK)'; $(TEST_FALLBACK) || status=1; \
	exit $$status

test-kernels: export MESHLEVEL_REQUIRE_KERNELS = 1
test-kernels: $(STAMP)
	$(TEST_KERNELS)

test-fallback: $(STAMP)
	$(TEST_FALLBACK)

# ruff, then the architecture contract of pyproject.toml ([tool.importlinter]: the layers, the backends'
# independence, the library never importing the CLI or click)
lint: $(STAMP)
	$(VENV)/bin/ruff check --output-format concise .
	$(VENV)/bin/lint-imports

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# the thesis's experiments at full size: tables, pictures and experiments/README.md (see there for the run time)
experiments: $(STAMP)
	$(PY) experiments/run.py

clean:
	rm -rf $(VENV) demo_out .pytest_cache
