# lamic: `make reproduce` runs every shipped config, `make test` runs the test suite.
# Only python3 and make are needed beforehand; both targets create .venv themselves.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
CONFIGS := configs/toy.yaml configs/icub_transport.yaml

.PHONY: install test reproduce clean

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -c requirements.lock -e '.[test]'
	touch $@

install: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

reproduce: $(STAMP)
	@for config in $(CONFIGS); do \
		$(BIN)/lamic run --config $$config || exit $$?; \
	done
	@echo "reports written under reports/: $(foreach c,$(CONFIGS),reports/$(basename $(notdir $(c)))/)"

clean:
	rm -rf runs/*/ $(filter-out reports/baseline/,$(wildcard reports/*/))
