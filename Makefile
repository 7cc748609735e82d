# The two set-up commands of the README: `make demo` (the main job) and `make test`.
VENV ?= .venv
STAMP := $(VENV)/.installed

.PHONY: demo test bench

$(STAMP): pyproject.toml .ci/install
	VENV=$(VENV) bash .ci/install
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/swarm-clean demo

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/swarm-clean bench
