# The whole thesis pipeline (Figure 6.1) on the project's own procedural head.
# Included by data/Makefile; run from the repository root as `make -C data demo`.
#
#   face-synth        stereo face database: 4 subjects x 7 expressions, a webcam sequence
#   stereo-annotate   left landmarks + stereo pairs -> .asf3d training shapes
#   aam-build         subjects s00-s02 -> model.amf (s03 is held out)
#   aam-track         the webcam sequence and s03's expressions -> one .asf3d per frame
#   puppet-render     the sample puppet driven by the tracked shapes -> PNG frames
#   contact-sheet     demo/contact-sheet.png and demo/expressions-*.png
#   blendshape-solve  ARKit weights of both takes and the ICT head animated by the
#                     sequence's (.glb), when ../shared/data/ict-facekit is there
#
# Every target is a real file, so `make -j2 demo` redoes only what changed.

SHELL := /bin/bash
DEMO ?= demo
SEED ?= 1
# Where cargo puts the release binaries (honours CARGO_TARGET_DIR).
BIN := $(or $(CARGO_TARGET_DIR),../target)/release
TOOLS := face-synth stereo-annotate aam-build aam-track puppet-render contact-sheet blendshape-solve
BINARIES := $(addprefix $(BIN)/,$(TOOLS))
PUPPET ?= puppet/head.obj
STRINGS ?= puppet/head.strings
# Metres per unit of the puppet (the sample head is in mm, the ICT head in cm).
PUPPET_UNIT ?= 0.001
# Extra face-synth options (the ICT variant sets --head ict).
SYNTH_ARGS ?=
# Landmark scheme of the database, the model and the strings (facecap-expressive adds the
# nose, cheek and jaw points: STRINGS must then be its strings file).
SCHEME ?= facecap-sparse
# Depth range searched by the stereo matcher (mm), and whether a pair that fails (a
# landmark with no match in range) may be left out of the training set.
DEPTH_RANGE ?= 320:700
ALLOW_FAILED_PAIRS ?=
# Extra aam-build options. The procedural head's painted, flat-shaded texture is the
# one case measured where grey textures beat the default edge features: with edge
# features the held-out subject's surprise is fitted with the brows on the eyes (9 px
# off), with grey all seven expressions fit within 3 px (BENCHMARKS.md); the ICT head
# uses the defaults (all seven within 1.7 px).
AAM_ARGS ?= --channels grey
# Extra figures (demo-ict: the two puppet drivers side by side).
EXTRA_FIGURES ?=
ICT ?= ../../shared/data/ict-facekit
EXPRESSIONS := happiness sadness fear anger surprise disgust
# The figures show the neutral first, the reference each expression is judged against.
FIGURE_EXPRESSIONS := neutral $(EXPRESSIONS)
comma := ,

# Headless wgpu (lavapipe) wants a private runtime folder.
export XDG_RUNTIME_DIR ?= $(shell d=/tmp/facecap-xdg-$$(id -u); mkdir -p $$d && chmod 700 $$d && echo $$d)

# $(call timed,STAGE,COMMAND): run COMMAND and print how long it took.
define timed
@s=$$(date +%s%N); $(2) || exit $$?; e=$$(date +%s%N); \
	awk -v s=$$s -v e=$$e 'BEGIN { printf "  %-34s %7.1f s\n", "$(1)", (e - s) / 1e9 }' | tee -a $(DEMO)/timings.txt
endef

.DELETE_ON_ERROR:
.PHONY: demo demo-ict binaries clean-demo readme-picture
.PRECIOUS: $(DEMO)/expr-puppet/%/.done

demo: $(DEMO)/contact-sheet.png $(DEMO)/expressions-input.png \
      $(DEMO)/expressions-frontal.png $(DEMO)/expressions-near-profile.png $(DEMO)/take/.done \
      $(EXTRA_FIGURES)
	@echo
	@echo "Pictures to look at (in data/$(DEMO)/):"
	@echo "  contact-sheet.png             webcam frame | fitted landmarks | puppet, every 3rd frame"
	@echo "  expressions-input.png         the held-out subject's neutral and six expressions, tracked"
	@echo "  expressions-frontal.png       the puppet driven by them, frontal (thesis Fig. 12.5)"
	@echo "  expressions-near-profile.png  the same, near profile (thesis Fig. 12.6)"
	@echo "  track/overlay/, puppet/       every frame"
	@echo "  puppet/take.glb               the puppet and the sequence, a morph target a frame (glTF)"
	$(if $(EXTRA_FIGURES),@echo "  expressions-drivers.png       input | puppet by its strings (RBF) | puppet by its blendshapes")
	@echo "  take/take.glb                 the ICT head with ARKit morph targets, animated by the sequence"
	@echo "                                (Blender: File > Import > glTF; also take/*.csv, the weights)"
	@echo "Stage timings: data/$(DEMO)/timings.txt"

binaries:
	cd .. && cargo build --release $(addprefix -p ,$(TOOLS))

$(BINARIES): binaries
	@true

$(DEMO)/db/manifest.json: $(BIN)/face-synth
	@mkdir -p $(DEMO)
	$(call timed,face-synth (db + sequence),$(BIN)/face-synth --out $(DEMO)/db --seed $(SEED) --subjects 4 --sequence 24 --scheme $(SCHEME) $(SYNTH_ARGS) -q)

$(DEMO)/shapes/report.json: $(DEMO)/db/manifest.json $(BIN)/stereo-annotate
	@mkdir -p $(DEMO)/shapes
	$(call timed,stereo-annotate batch,$(BIN)/stereo-annotate batch --calib $(DEMO)/db/rig.ini \
		--left-landmarks '$(DEMO)/db/faces/*.asf' --depth-range $(DEPTH_RANGE) --fill-from-prior --out $(DEMO)/shapes \
		--json $(DEMO)/shapes/report.json -q $(if $(ALLOW_FAILED_PAIRS),|| echo "  (some pairs failed; training on the others)"))

$(DEMO)/model.amf: $(DEMO)/shapes/report.json $(BIN)/aam-build
	$(call timed,aam-build (s00-s02),$(BIN)/aam-build $(DEMO)/shapes/s0[0-2]_*.asf3d \
		--scheme $(SCHEME) $(AAM_ARGS) -o $@)

$(DEMO)/track/summary.csv: $(DEMO)/model.amf $(BIN)/aam-track
	$(call timed,aam-track (sequence),$(BIN)/aam-track $(DEMO)/model.amf --out $(DEMO)/track \
		--overlay $(DEMO)/track/overlay '$(DEMO)/db/sequence/*.png' -q)

$(DEMO)/expr-track/summary.csv: $(DEMO)/model.amf $(BIN)/aam-track
	$(call timed,aam-track (s03 expressions),$(BIN)/aam-track $(DEMO)/model.amf --out $(DEMO)/expr-track \
		--independent --overlay $(DEMO)/expr-track/overlay '$(DEMO)/db/faces/s03_*.left.png' -q)

$(DEMO)/puppet/.done: $(DEMO)/track/summary.csv $(BIN)/puppet-render $(PUPPET) $(STRINGS)
	$(call timed,puppet-render (sequence),$(BIN)/puppet-render --puppet $(PUPPET) --strings $(STRINGS) \
		--out $(DEMO)/puppet --glb $(DEMO)/puppet/take.glb --metres-per-unit $(PUPPET_UNIT) $(DEMO)/track/*.asf3d)
	@touch $@

$(DEMO)/expr-puppet/%/.done: $(DEMO)/expr-track/summary.csv $(BIN)/puppet-render $(PUPPET) $(STRINGS)
	$(call timed,puppet-render (expressions $*),$(BIN)/puppet-render --puppet $(PUPPET) --strings $(STRINGS) \
		--camera $* --base $(DEMO)/expr-track/s03_neutral.left.asf3d \
		--out $(DEMO)/expr-puppet/$* $(DEMO)/expr-track/s03_*.left.asf3d)
	@touch $@

# ARKit weights against the ICT-FaceKit head (its blendshapes are the basis): the
# sequence as CSV, JSON and an animated .glb, the held-out expressions as CSV.
HAVE_ICT := $(wildcard $(ICT)/blendshapes.tar.gz)
$(DEMO)/take/.done: $(DEMO)/track/summary.csv $(DEMO)/expr-track/summary.csv $(BIN)/blendshape-solve
	@mkdir -p $(DEMO)/take
	$(call timed,blendshape-solve (sequence),$(if $(HAVE_ICT),$(BIN)/blendshape-solve --ict-dir $(ICT) \
		--csv $(DEMO)/take/take.csv --json $(DEMO)/take/take.json --glb $(DEMO)/take/take.glb --fps 25 \
		$(DEMO)/track/*.asf3d -q,echo "  blendshape-solve skipped: $(ICT) is missing (the ICT-FaceKit head is the basis of the ARKit weights)"))
	$(if $(HAVE_ICT),$(call timed,blendshape-solve (s03 expressions),$(BIN)/blendshape-solve --ict-dir $(ICT) \
		--temporal 0 --base $(DEMO)/expr-track/s03_neutral.left.asf3d --csv $(DEMO)/take/expressions.csv \
		$(DEMO)/expr-track/s03_*.left.asf3d -q))
	@touch $@

SHEET_FRAMES = $(shell seq -f '%04g' 0 3 23)

$(DEMO)/contact-sheet.png: $(DEMO)/puppet/.done $(BIN)/contact-sheet
	$(call timed,contact-sheet,$(BIN)/contact-sheet -o $@ --columns 3 --title "facecap: webcam -> sparse 2D-to-3D AAM -> puppet" \
		--captions input$(comma)fitted$(comma)puppet --name-captions \
		$(foreach f,$(SHEET_FRAMES),$(DEMO)/db/sequence/frame_$(f).png $(DEMO)/track/overlay/frame_$(f).png $(DEMO)/puppet/frame_$(f).png))

$(DEMO)/expressions-input.png: $(DEMO)/expr-track/summary.csv $(BIN)/contact-sheet
	$(BIN)/contact-sheet -o $@ --columns 4 --title "tracked input (held-out subject s03)" --name-captions \
		$(foreach e,$(FIGURE_EXPRESSIONS),$(DEMO)/expr-track/overlay/s03_$(e).left.png)

# The ICT puppet by its strings (the thesis's way), for the drivers figure.
$(DEMO)/expr-puppet-strings/.done: $(DEMO)/expr-track/summary.csv $(BIN)/puppet-render $(PUPPET) $(STRINGS)
	$(call timed,puppet-render (expressions by strings),$(BIN)/puppet-render --puppet $(PUPPET) --strings $(STRINGS) \
		--drive strings --base $(DEMO)/expr-track/s03_neutral.left.asf3d \
		--out $(DEMO)/expr-puppet-strings $(DEMO)/expr-track/s03_*.left.asf3d)
	@touch $@

$(DEMO)/expressions-drivers.png: $(DEMO)/expr-puppet/frontal/.done $(DEMO)/expr-puppet-strings/.done $(BIN)/contact-sheet
	$(BIN)/contact-sheet -o $@ --columns 3 --title "held-out s03: input, puppet by strings (RBF), by blendshapes" \
		--captions input$(comma)strings$(comma)arkit --name-captions \
		$(foreach e,$(FIGURE_EXPRESSIONS),$(DEMO)/expr-track/overlay/s03_$(e).left.png $(DEMO)/expr-puppet-strings/s03_$(e).left.png $(DEMO)/expr-puppet/frontal/s03_$(e).left.png)

$(DEMO)/expressions-%.png: $(DEMO)/expr-puppet/%/.done $(BIN)/contact-sheet
	$(BIN)/contact-sheet -o $@ --columns 4 --title "puppet, $* view" --name-captions \
		$(foreach e,$(FIGURE_EXPRESSIONS),$(DEMO)/expr-puppet/$*/s03_$(e).left.png)

clean-demo:
	rm -rf $(DEMO)

# The smaller contact sheet shown in the README (committed): `make -C data readme-picture`.
README_FRAMES = 0000 0007 0014 0021
readme-picture: $(DEMO)/puppet/.done $(BIN)/contact-sheet
	@mkdir -p readme
	$(BIN)/contact-sheet -o readme/contact-sheet.png --columns 3 --cell 240x180 \
		--title "webcam -> sparse 2D-to-3D AAM -> puppet" --captions input$(comma)fitted$(comma)puppet --name-captions \
		$(foreach f,$(README_FRAMES),$(DEMO)/db/sequence/frame_$(f).png $(DEMO)/track/overlay/frame_$(f).png $(DEMO)/puppet/frame_$(f).png)

# The same pipeline on the ICT-FaceKit head from ../shared (when it is there): the
# database is rendered from the ICT head and the ICT head is the puppet.
demo-ict:
	@if [ -f $(ICT)/generic_neutral_mesh.obj ]; then \
		$(MAKE) demo DEMO=demo-ict SYNTH_ARGS="--head ict --ict-dir $(ICT)" \
			PUPPET=$(ICT)/generic_neutral_mesh.obj STRINGS=puppet/ict-facekit.strings \
			DEPTH_RANGE=300:900 ALLOW_FAILED_PAIRS=1 AAM_ARGS= PUPPET_UNIT=0.01 \
			EXTRA_FIGURES=demo-ict/expressions-drivers.png; \
	else \
		echo "demo-ict: $(ICT)/generic_neutral_mesh.obj is missing (the ICT-FaceKit head from ../shared/data)"; exit 1; \
	fi
