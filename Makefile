# The two set-up commands of the README: `make demo` (the main job) and `make test`.
VENV ?= .venv
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test  # the tests also need the extras the client and Ray tests use

.PHONY: demo test bench

$(STAMP): pyproject.toml .ci/install
	VENV=$(VENV) bash .ci/install
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/swarm-clean demo

$(TEST_STAMP): pyproject.toml .ci/install
	VENV=$(VENV) SWARM_CLEAN_EXTRAS="test,ray,clients" bash .ci/install
	touch $(STAMP) $(TEST_STAMP)

test: $(TEST_STAMP)
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/swarm-clean bench
