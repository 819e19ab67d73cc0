# flatpack: the whole user interface is `make setup`, `make test` and `make kit MODEL=...`.
PYTHON ?= python3.12
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
MODEL  ?=
OUT    ?=
ARGS   ?=
# a MODEL not found as given is looked up in examples/
MODEL_PATH = $(if $(wildcard $(MODEL)),$(MODEL),$(if $(wildcard examples/$(MODEL)),examples/$(MODEL),$(MODEL)))

.PHONY: setup test kit inspect bench eval lint examples clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 12), "flatpack needs Python >= 3.12"' \
	  || { echo "flatpack needs Python >= 3.12 as '$(PYTHON)' (set PYTHON=...)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	@touch $@

test: $(STAMP)
	$(BIN)/python -m pytest -q $(ARGS)

kit: $(STAMP)
	@test -n "$(MODEL)" || { echo "usage: make kit MODEL=path/to/model.obj [OUT=folder] [ARGS='--type cabinet']"; exit 2; }
	$(BIN)/flatpack kit "$(MODEL_PATH)" $(if $(OUT),-o "$(OUT)") $(ARGS)

inspect: $(STAMP)
	@test -n "$(MODEL)" || { echo "usage: make inspect MODEL=path/to/model.obj [OUT=folder]"; exit 2; }
	$(BIN)/flatpack inspect "$(MODEL_PATH)" $(if $(OUT),-o "$(OUT)") $(ARGS)

bench: $(STAMP)
	$(BIN)/python -m flatpack.bench $(ARGS)

eval: $(STAMP)
	$(BIN)/flatpack eval ../shared/data/meshes/MANIFEST.tsv -o reports/eval $(ARGS)

examples: $(STAMP)
	$(BIN)/python examples/make_examples.py

lint: $(STAMP)
	$(BIN)/ruff check src tests examples

clean:
	rm -rf out bench reports .pytest_cache
