# The two commands a newcomer needs: `make demo` and `make test`.
# Both create .venv and install dmt-sketch (editable) with torch pinned by constraints.txt.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
DEMO_OUT ?= out/demo

.PHONY: install test lint demo clean web-tools

$(STAMP): pyproject.toml constraints.txt examples/dmt-plugin-example/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,batch,studio]' -e examples/dmt-plugin-example
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# Real clients for the exporter tests (Debian's chromium, npm's lottie-web + playwright-core).
# Best effort: where they cannot be installed the browser tests skip and say why.
web-tools:
	-@command -v chromium >/dev/null 2>&1 || { command -v apt-get >/dev/null 2>&1 && \
		apt-get update -qq >/dev/null && \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
		echo "chromium could not be installed: browser tests will skip"
	-@command -v npm >/dev/null 2>&1 && (cd tests/web && npm install --no-audit --no-fund --silent) || \
		echo "npm packages could not be installed: browser tests will skip"

# The tests whose tolerances depend on floating-point rounding, run a second time with MKL and
# torch held to their AVX2 kernels: an AVX-512 machine then sees what an AVX2 laptop gets.
NUMERIC_TESTS := tests/plugins/test_contracts_builtin.py tests/core/testing/test_contracts_reference.py \
	tests/core/testing/test_contract_kit.py tests/core/testing/test_planted_bugs.py tests/cli/test_scaffold.py \
	tests/plugins/rasterizers/test_soft_rasterizer.py tests/core/motion/test_trajectory.py tests/plugins/losses/test_losses.py \
	tests/plugins/encoders/test_encoders.py tests/core/evaluation/test_metrics.py tests/plugins/maskers/test_sam_masker.py \
	examples/dmt-plugin-example/tests
AVX2 := MKL_ENABLE_INSTRUCTIONS=AVX2 ATEN_CPU_CAPABILITY=avx2

test: lint web-tools
	$(BIN)/python -m pytest tests examples/dmt-plugin-example/tests
	$(AVX2) $(BIN)/python -m pytest -q -p no:cacheprovider $(NUMERIC_TESTS)

demo: $(STAMP)
	$(BIN)/dmt demo -o $(DEMO_OUT)

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache tests/web/node_modules
