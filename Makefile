# The two set-up commands of the README: `make demo` (the main job) and `make test`.
VENV ?= .venv
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test  # the tests also need the extras the client and Ray tests and the docs use

.PHONY: demo test bench

$(STAMP): pyproject.toml .ci/install
	VENV=$(VENV) bash .ci/install
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/swarm-clean demo

$(TEST_STAMP): pyproject.toml .ci/install
	VENV=$(VENV) SWARM_CLEAN_EXTRAS="test,ray,tune,clients,docs" bash .ci/install
	touch $(STAMP) $(TEST_STAMP)

test: $(TEST_STAMP)
	$(VENV)/bin/python -m pytest -q
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet --site-dir site  # the docs site: a broken link or page fails

bench: $(STAMP)
	$(VENV)/bin/swarm-clean bench
