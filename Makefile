# homerisk: `make demo` runs the whole pipeline on embedded data, `make test` runs the suite.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

export PREFECT_SERVER_ANALYTICS_ENABLED := false
export DO_NOT_TRACK := 1
unexport PREFECT_API_URL

.PHONY: demo test bench bench-quick clean install screenshot

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/homerisk demo

test: $(STAMP)
	$(BIN)/python -m pytest

screenshot: $(STAMP)   # the README's picture of the annotation app (needs chromium + chromedriver)
	$(BIN)/python docs/images/screenshot_annotate.py

bench-quick: $(STAMP)
	$(BIN)/python -m bench --quick

bench: $(STAMP)
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) var .pytest_cache
