# A make pipeline over the sample surfaces: add noise to the clean field, smooth it with Beltrami at
# three β on both backends, compare each result with the clean field, collect one table.
#
#   make -j2            # from clean: every step, two at a time
#   make -q             # exits 0: everything is up to date
#   make ML=meshlevel   # the meshlevel on PATH instead of the repository's
#
# Every command is deterministic (noise by its seed), writes its output whole or not at all, and
# exits 0 / 1 (bad data) / 2 (bad usage) / 130 / 143 (signals), so make's timestamps and -k can be
# trusted. Outputs go to OUT (default: out/ here).

HERE     := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))
REPO     := $(abspath $(HERE)/../..)
ML       ?= $(REPO)/.venv/bin/meshlevel
DATA     ?= $(REPO)/sample_data
OUT      ?= $(HERE)/out
SURFACES ?= sphere_pattern torus_image
BETAS    ?= 1 3 10
BACKENDS ?= explicit implicit
SIGMA    ?= 0.2
SEED     ?= 1
TIME     ?= 0.01

# sample_data/README.md: each surface's noise-free field is "clean"; torus_image is a VTK file
ext = $(if $(filter torus_image,$(1)),vtk,ply)
RUNS  := $(foreach s,$(SURFACES),$(foreach b,$(BETAS),$(foreach k,$(BACKENDS),$(s).beta$(b).$(k))))
TABLE := $(OUT)/table.tsv

.PHONY: all clean
.DELETE_ON_ERROR:
.SECONDARY:  # keep the noisy and smoothed files: they are results too, and make -q checks them
all: $(TABLE)

$(OUT)/noisy $(OUT)/smoothed $(OUT)/compare:
	mkdir -p $@

# noisy/S.ply: the clean field plus N(0, SIGMA²) noise, seed SEED
.SECONDEXPANSION:
$(OUT)/noisy/%.ply: $(DATA)/$$*.$$(call ext,$$*) | $(OUT)/noisy
	$(ML) noise $< $@ --field clean --sigma $(SIGMA) --seed $(SEED) -q

# smoothed/S.betaB.BACKEND.ply and its report
$(OUT)/smoothed/%.ply: $(OUT)/noisy/$$(word 1,$$(subst ., ,$$*)).ply | $(OUT)/smoothed
	$(ML) smooth $< $@ --field clean --beta $(patsubst beta%,%,$(word 2,$(subst ., ,$*))) --time $(TIME) \
	    --backend $(word 3,$(subst ., ,$*)) --report $(OUT)/smoothed/$*.json -q

# compare/RUN.tsv: the result against the noise-free field (metric<TAB>value lines)
$(OUT)/compare/%.tsv: $(OUT)/smoothed/%.ply $(DATA)/$$(word 1,$$(subst ., ,$$*)).$$(call ext,$$(word 1,$$(subst ., ,$$*))) \
                      | $(OUT)/compare
	$(ML) compare $(word 2,$^) $< --field clean > $@.tmp && mv $@.tmp $@

# table.tsv: one row per run
$(TABLE): $(foreach r,$(RUNS),$(OUT)/compare/$(r).tsv)
	{ printf 'surface\tbeta\tbackend\trelative_rmse\tpearson_r\n'; \
	  for f in $^; do r=$$(basename $$f .tsv); set -- $$(echo $$r | tr . ' '); \
	    printf '%s\t%s\t%s\t%s\t%s\n' $$1 $${2#beta} $$3 \
	      "$$(awk '$$1 == "relative_rmse" {print $$2}' $$f)" "$$(awk '$$1 == "pearson_r" {print $$2}' $$f)"; \
	  done; } > $@.tmp && mv $@.tmp $@
	@cat $@

clean:
	rm -rf $(OUT)
