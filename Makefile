# Every target bootstraps .venv first (idempotent; seconds when up to date).
VENV   := .venv
PYTHON := $(VENV)/bin/python

.PHONY: bootstrap demo test test-slow bench lint clean

bootstrap:
	tools/bootstrap.sh

demo: bootstrap
	$(VENV)/bin/cdpr-accuracy analyze config/merlet2019_planar.yaml
	$(VENV)/bin/cdpr-accuracy analyze config/merlet2019_planar_lengths.yaml

# Default marker selection (pytest.ini) excludes `slow`.
test: bootstrap
	$(PYTHON) -m pytest test

# The slow tests include a colcon workspace build, so colcon is installed first.
test-slow:
	tools/bootstrap.sh --colcon
	CDPR_SLOW_TESTS=1 $(PYTHON) -m pytest test -m slow

# The same two commands as test/test_lint.py (paths in ruff.toml and mypy.ini).
lint: bootstrap
	$(PYTHON) -m ruff check
	$(PYTHON) -m mypy

bench: bootstrap
	@set -e; found=0; for f in bench/*.py; do \
	    [ -f "$$f" ] || continue; found=1; \
	    echo "== $$f"; $(PYTHON) "$$f"; \
	done; [ $$found = 1 ] || echo "no bench/*.py"

clean:
	rm -rf $(VENV) $(VENV).lock build install log
