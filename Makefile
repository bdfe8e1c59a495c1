# gesturegen — two commands do all the set-up: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out

.PHONY: demo test bench clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $@

demo: $(VENV)/.installed
	mkdir -p $(OUT)
	$(BIN)/gesturegen generate examples/hello.wav -o $(OUT)/hello.bvh --video $(OUT)/hello.mp4
	@echo "demo: the animation is $(OUT)/hello.bvh (open it in Blender: File > Import > BVH), the preview $(OUT)/hello.mp4"

test: $(VENV)/.installed
	$(BIN)/python -m pytest -q

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/run_all.py --out $(OUT)/bench

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
