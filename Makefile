# Two commands do all set-up on a fresh machine:
#   make demo   - install, then run the main job on embedded defaults
#   make test   - install, then run the test suite
PY := .venv/bin/python
STAMP := .venv/.installed

.PHONY: demo test install bench

$(STAMP): pyproject.toml scripts/install.sh
	bash scripts/install.sh
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	.venv/bin/sprayer demo

test: $(STAMP)
	$(PY) -m pytest -q
