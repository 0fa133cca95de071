"""The package's folders import downwards only: neuron math at the bottom, entry points at the top.

Every import in every module counts, a function-level one too (it hides an arrow, it does not remove it).
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "osfd_torchrl"
# the layers, lowest first; an area may import its own layer's shared modules (rank 0) and any lower layer
LAYERS = [
    {"errors", "extras", "cli", "spiking"},           # plain helpers and the LIF math
    {"modules"},                                      # the LIF core and TensorDict plumbing
    {"models", "envs", "energy", "algorithms"},       # model families, environments, energy, TorchRL learners
    {"training"},                                     # config -> objects, the loop's parts, checkpoints, evaluation
    {"export", "report"},                             # NIR export, reports (read runs)
    {"train", "evaluate", "demo", "__init__"},         # entry points and the package's front door
]
RANK = {area: i for i, layer in enumerate(LAYERS) for area in layer}


def _area(module: str) -> str:
    """``osfd_torchrl.training.load`` -> ``training``; ``osfd_torchrl.train`` -> ``train``."""
    return module.split(".")[1] if module.count(".") >= 1 else "__init__"


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import of the package in ``path``."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    if parts[-1] == "__init__":
        package = parts[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            names = [name] + [f"{name}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for n in names:
            if n.startswith("osfd_torchrl.") and n.count(".") >= 1:
                out.append((node.lineno, n))
                break
    return out


def _violations() -> list[str]:
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = "__init__" if path.parent == PACKAGE and path.stem == "__init__" else \
            (path.stem if path.parent == PACKAGE else path.relative_to(PACKAGE).parts[0])
        for line, module in _imports(path):
            there = _area(module)
            if there == here or there not in RANK:
                continue
            if RANK[there] > RANK[here] or (RANK[there] == RANK[here] and RANK[here] != 0):
                bad.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {here} (layer {RANK[here]}) imports "
                           f"{module} (layer {RANK[there]})")
    return bad


def test_every_folder_of_the_package_has_a_layer():
    areas = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()} - {"conf"}
    areas |= {p.stem for p in PACKAGE.glob("*.py")}
    assert areas <= set(RANK), sorted(areas - set(RANK))


def test_no_import_runs_from_a_lower_layer_to_a_higher_one_or_sideways():
    assert _violations() == []


@pytest.mark.parametrize("area", ["training", "modules", "models", "spiking", "envs", "algorithms"])
def test_the_library_never_reaches_the_entry_points_the_report_or_the_study(area):
    for path in (PACKAGE / area).rglob("*.py"):
        text = path.read_text()
        for line, module in _imports(path):
            assert _area(module) not in ("train", "evaluate", "report"), f"{path}:{line} imports {module}"
        assert "import reproduce" not in text and "import paper" not in text and "study" not in {
            m.split(".")[0] for _, m in _imports(path)}, path
