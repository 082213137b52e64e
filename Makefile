# barc-bench: two commands do all set-up on a fresh machine.
#   make demo   creates .venv, installs everything, runs the main job (short BaRC run on the car)
#   make test   creates/updates .venv and runs the test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Debian packages for headless MuJoCo rendering (Mesa EGL) and for the test that renders the leaderboard's
# HTML page in headless Chromium (tests/test_html_page.py); installed only where missing.
GL_DEBS := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
BROWSER_DEBS := chromium-headless-shell
DEMO_OUT ?= runs/demo

.PHONY: all setup demo test recheck lint bench clean gl

all: test

gl:
	@missing=""; for p in $(GL_DEBS) $(BROWSER_DEBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages for headless rendering and the HTML page's test:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi; \
	  $$SUDO apt-get update -q && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -q $$missing; \
	fi

$(STAMP): pyproject.toml constraints.txt
	$(MAKE) gl
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/barc-bench demo --out $(DEMO_OUT)

test: $(STAMP) gl  ## gl again: a .venv made before a package joined the lists gets it too
	MUJOCO_GL=egl $(BIN)/python -m pytest -q -n 2 --dist loadfile

recheck: $(STAMP)  ## CI's rotating re-check: one bound board record, one kept iteration retrained, drawn by date
	$(BIN)/barc-bench verify leaderboard/results tests/fixtures/portable/results --records 1 --retrain-sample 1 \
	    --sample-seed $$(date -u +%Y%m%d)

lint: $(STAMP)
	$(BIN)/ruff check barc_bench tests bench studies examples
	$(BIN)/ruff format --check barc_bench tests bench studies examples
	$(BIN)/python .ci/typecheck.py

bench: $(STAMP)  ## every bench/ script, then one table of their figures (say what else ran)
	MUJOCO_GL=egl OMP_NUM_THREADS=1 $(BIN)/python bench/all.py

clean:
	rm -rf $(VENV) build *.egg-info
