# The two commands of the README: `make demo` and `make test`. Everything they need is
# installed from the package registries into .venv (and Debian's chromium for browser tests).
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: install demo test lint chromium bench

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

chromium:
	@command -v chromium >/dev/null || { \
		echo "Installing Debian's chromium for the browser tests"; \
		apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; }

demo: install
	$(VENV)/bin/tapvid-annotator demo

lint: install
	$(PY) -m ruff check .

# The client's node tests: every *.test.mjs under tests/web/, its subfolders too, named one
# by one (Node 21 and later run a folder argument as a module instead of searching it).
test: install chromium lint
	$(PY) -m pytest -n 2 --dist loadfile --durations=20
	@if ls tests/web/*.test.mjs >/dev/null 2>&1; then \
		node --test $$(find tests/web -name '*.test.mjs' | sort); fi
