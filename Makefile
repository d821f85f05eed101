# Quickstart: `make demo` (install + run the main job on the embedded demo), `make test`.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo test install install-test lint typecheck clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# Runtime install: library + CLI + the model back-ends the bundled default checkpoints need
# (CPU torch 2.13.0, transformers) + Java (for the COCO caption metrics) + a C compiler when
# one can be installed (pip compiles the interpreter core with mypyc; else it installs pure Python).
$(VENV)/.installed: $(BIN)/python pyproject.toml setup.py
	./scripts/ensure-java.sh
	./scripts/ensure-cc.sh $(BIN)/python
	$(BIN)/pip install -q -e ".[models]"
	touch $@

# Test install adds the model back-ends (CPU torch, pinned), the LLM client and `transformers
# serve` (the endpoint tests), Ray (the `--backend ray` tests) and the test tools. The peer
# executor (EAI's evolving graph, for the side-by-side tests and bench)
# installs without its declared dependencies (pddlgym, openai, ipdb, ...): its evolving_graph
# imports only numpy. eai-eval (EAI's evaluator, for `vheval eai`'s verdict tests and bench) ships
# its own, different `virtualhome_eval`, so it goes to a folder of its own, also without its
# declared dependencies: its VirtualHome action-sequencing path imports only numpy.
$(VENV)/.installed-test: $(VENV)/.installed
	$(BIN)/pip install -q -e '.[models,llm,ray,test,dev]'
	$(BIN)/pip install -q --no-deps 'virtualhome-eval==0.1.1'
	$(BIN)/pip install -q --no-deps --upgrade --target $(VENV)/peers/eai-eval 'eai-eval==1.0.5'
	touch $@

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

demo: install
	$(BIN)/vheval run

test: install-test
	$(BIN)/python -m pytest -q

lint: install-test
	$(BIN)/ruff check vheval cli tests

typecheck: install-test
	$(BIN)/mypy vheval cli

clean:
	rm -rf $(VENV) runs .pytest_cache
