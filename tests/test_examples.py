"""The examples run as written, and the README's excerpt of the pipeline example is the file's own code."""

import importlib.util
import math
from pathlib import Path

import pytest
import torch

pytestmark = pytest.mark.core

ROOT = Path(__file__).parents[1]
EXAMPLE = ROOT / "examples" / "dqn_pipeline.py"


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_dqn_pipeline_example_collects_its_budget_and_learns_from_stored_state():
    result = _load(EXAMPLE).main(frames=200)
    assert result["frames"] == 200 and result["updates"] == 50  # one update per 4 frames
    assert math.isfinite(result["last_loss"]) and result["weight_change"] > 0
    assert result["state_keys"] == ["lif_v", "lif_psi"]
    data = result["last_batch"]
    done, init = data["next", "done"].squeeze(-1), data["is_init"].squeeze(-1)
    assert init.any(), "a 100-step batch of a maze with 100-step episodes holds an episode start"
    for k in result["state_keys"]:  # the primer made the membranes env state: carried, zero at episode starts
        assert torch.equal(data[k][1:][~done[:-1]], data["next", k][:-1][~done[:-1]]), k
        assert (data[k][init] == 0).all(), k
        assert data["next", k].abs().sum() > 0, f"{k} never moved"


def test_the_readmes_excerpt_of_the_pipeline_example_is_the_files_own_lines_in_order():
    code = [ln.strip() for ln in EXAMPLE.read_text().splitlines()]  # the excerpt drops the function's indent
    readme = (ROOT / "README.md").read_text()
    block = readme.split("Its heart (excerpt", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    shown = [ln.strip() for ln in block.splitlines() if ln.strip() and not ln.strip().startswith("# ...")]
    assert len(shown) >= 10
    at = 0
    for line in shown:  # each excerpt line is a line of the file, after the one before it
        assert line in code[at:], f"README's excerpt line not in examples/dqn_pipeline.py (in order): {line!r}"
        at = code.index(line, at) + 1
