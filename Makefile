# MSight: `make demo` runs the stack on the built-in site, `make test` runs the test suite.
# Both create .venv (Python 3.11 + pip) and install every package of the repo into it, editable.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PACKAGES := shared cli services/edge-perception services/rsu-bridge services/cloud-gateway \
            services/archiver services/trajectory-api training sim
PYPROJECTS := $(addsuffix /pyproject.toml,$(PACKAGES))
STAMP := $(VENV)/.installed

.PHONY: install demo test lint bench clean train-deps

$(STAMP): $(PYPROJECTS) requirements-dev.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(addprefix -e ,$(PACKAGES)) -r requirements-dev.txt
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/msight up --site state-ellsworth --for $${DEMO_SECONDS:-60}

test: $(STAMP)
	$(BIN)/pytest -q tests

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/msight bench contracts

# Training only (never needed at run time): CPU torch from the wheel on disk.
train-deps: $(STAMP)
	$(BIN)/python -m pip install torch==2.13.0

clean:
	rm -rf $(VENV) .msight .pytest_cache
