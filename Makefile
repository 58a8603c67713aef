# The two commands of the README:
#   make book   set everything up (virtual environment, compiled kernels) and build the book
#   make test   set everything up and run the tests
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup book book-quick test bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(VENV)/.deps: environment.txt | $(BIN)/python
	$(BIN)/pip install -q -r environment.txt
	touch $@

setup: $(VENV)/.deps
	$(BIN)/pip install -q --no-build-isolation -e .

book: setup
	$(BIN)/lampreyib book

book-quick: setup
	$(BIN)/lampreyib book --quick

test: setup
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/lampreyib bench muscle --json
	$(BIN)/lampreyib bench fluid --json

clean:   # the C files Cython generates from ext/*.pyx, not the kernel sources ext/*_c.c
	rm -rf build book/_build lampreyib/*.so $(patsubst %.pyx,%.c,$(wildcard ext/*.pyx))
