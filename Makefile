# The two commands of the README. Each creates (or reuses) the local virtual environment .venv.
VENV   ?= .venv
PYTHON ?= python3
PORT   ?= 5006
STAMP  := $(VENV)/.installed

.PHONY: serve test bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	$(VENV)/bin/python -m pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

serve: $(STAMP)
	$(VENV)/bin/panel serve dashboard/app.py --port $(PORT) --auth-module dashboard/hosts.py --static-dirs docs=docs --session-token-expiration 86400 --allow-websocket-origin localhost:$(PORT) --allow-websocket-origin 127.0.0.1:$(PORT)

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/python -m pytest

bench: $(STAMP)
	$(VENV)/bin/python bench/objective.py
	$(VENV)/bin/python bench/optimise.py
	$(VENV)/bin/python bench/ui.py
