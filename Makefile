# The two set-up commands of a fresh machine are `make demo` and `make test` (see README).
PYTHON ?= python3.11
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: demo test test-vcan bench clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/rtloop casestudy --out out/casestudy

test: $(BIN)/.installed
	$(BIN)/python -m pytest

# Real SocketCAN tests in a QEMU guest (the host kernel has no CAN); see docs/vcan.md.
test-vcan: $(BIN)/.installed
	bash tests/vcan/setup_host.sh
	bash tests/vcan/run_in_vm.sh

bench: $(BIN)/.installed
	$(BIN)/python -m bench.run --out out/bench.json $(BENCH)

clean:
	rm -rf $(VENV) out build *.egg-info
