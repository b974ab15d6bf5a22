# The two set-up commands of the README. Both create .venv on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
ARM    := $(VENV)/bin/arm
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

.PHONY: demo test test-loaded bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,plot,lsp,view]'
	$(PY) -m compileall -q interpreter robot grammar >/dev/null  # bytecode, as a wheel install has (start-up)
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

demo: $(STAMP)
	@echo "== check every example program (a dry run of every motion sample) =="
	$(ARM) check programs/*.arm
	@echo "== run the drawing on the built-in emulator of the servo chain (2x real time) =="
	@mkdir -p out
	$(ARM) run programs/draw.arm --emulator-speed 2 --log out/draw-run.npz
	@echo "== the plan, with the executed path over it =="
	$(ARM) plot programs/draw.arm --log out/draw-run.npz -o out/draw.png
	$(ARM) reach --z 15 --pitch -60 programs/draw.arm -o out/draw-reach.png
	@echo "== the same in 3-D, to scrub and play in a browser (one self-contained page) =="
	$(ARM) view programs/draw.arm --log out/draw-run.npz -o out/draw.html

# One worker a core (pytest-xdist), a test file to a worker: most tests wait on an emulated arm's
# real time or on a subprocess, so two files at once take about half as long.
PYTEST := $(PY) -m pytest -n auto --dist loadfile

test: $(STAMP)
	$(PYTEST)

# The suite must pass on a busy machine: the same tests with two CPU-bound processes beside them.
test-loaded: $(STAMP)
	@echo "== every test, with two CPU-bound processes running beside the suite =="
	@$(PY) -c "while True: pass" >/dev/null 2>&1 & p1=$$!; \
	 $(PY) -c "while True: pass" >/dev/null 2>&1 & p2=$$!; \
	 trap 'kill $$p1 $$p2 2>/dev/null' EXIT INT TERM; \
	 $(PYTEST)

bench: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[bench]'
	$(PY) bench/ik.py
	$(PY) bench/compile.py
	$(PY) bench/runtime.py
	$(PY) bench/lsp.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis out
