# The two set-up commands of the README. Both create .venv on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
ARM    := $(VENV)/bin/arm
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

.PHONY: demo test bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,plot]'
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

demo: $(STAMP)
	@echo "== the zero pose, forward and inverse =="
	$(ARM) fk 2048 2048 2048 2048
	$(ARM) ik 200 0 100 --pitch -60
	@echo "== a target out of reach: the reason and the pitches that would work =="
	-$(ARM) ik 372 0 0 --pitch 0

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[bench]'
	$(PY) bench/ik.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
