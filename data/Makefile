# Sample data for facecap, rebuilt from the repository alone (no ../shared needed).
#
#   make -C data sample        the sample database under data/sample (procedural head)
#   make -C data clean-sample  remove it
#   make -C data demo          the whole pipeline on the procedural head (demo.mk)
#   make -C data demo-ict      the same on the ICT-FaceKit head from ../shared
#
# The sample is deterministic: the same command gives byte-identical files on every
# machine (see data/sample/manifest.json for every parameter and the seed).

CARGO ?= cargo
SAMPLE_DIR ?= sample
FACE_SYNTH = $(CARGO) run --release -q -p face-synth --

.PHONY: sample clean-sample

sample:
	$(FACE_SYNTH) --out $(SAMPLE_DIR) --seed 1 --subjects 3 --sequence 24 \
		--chessboards 4 --corner-target --export-obj $(SAMPLE_DIR)/procedural-head.obj -q

clean-sample:
	rm -rf $(SAMPLE_DIR)

# The whole pipeline demo: `make -C data demo` (see demo.mk).
include demo.mk
