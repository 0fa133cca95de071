"""The package as a user installs it: a wheel built from this checkout, installed into a fresh virtual
environment with the core dependencies alone, used from a directory outside the checkout.

Slow (a venv and pip installs, about two minutes): ``make test-wheel`` runs it, and CI does.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.e2e]
ROOT = Path(__file__).parents[1]
TORCH_PIN = os.environ.get("TORCH_PIN", "torch==2.13.0")  # the Makefile's: the CPU build on this machine's disk


def _run(args, cwd, check=True, **kw) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    out = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, **kw)
    if check and out.returncode != 0:
        pytest.fail(f"{' '.join(map(str, args))} exited {out.returncode}:\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}")
    return out


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python of a fresh venv holding the wheel and its core dependencies, a directory outside the checkout)."""
    tmp = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", ROOT, "-w", tmp / "dist"], cwd=tmp, timeout=600)
    wheel = next((tmp / "dist").glob("osfd_torchrl-*.whl"))
    _run([sys.executable, "-m", "venv", tmp / "venv"], cwd=tmp, timeout=300)
    python = tmp / "venv" / "bin" / "python"
    _run([python, "-m", "pip", "install", "-q", TORCH_PIN], cwd=tmp, timeout=900)
    _run([python, "-m", "pip", "install", "-q", wheel], cwd=tmp, timeout=900)
    away = tmp / "elsewhere"
    away.mkdir()
    return python, away, wheel


def test_the_core_alone_imports_and_builds_every_family_outside_the_checkout(installed):
    python, away, _ = installed
    script = textwrap.dedent("""
        import importlib.util, osfd_torchrl
        from osfd_torchrl import FAMILIES, LIFCore, make_model
        assert "site-packages" in osfd_torchrl.__file__, osfd_torchrl.__file__
        for name in ("mujoco", "matplotlib", "rliable", "imageio", "miniworld", "nir"):
            assert importlib.util.find_spec(name) is None, name + " came with the core"
        for family in FAMILIES:
            net = make_model(family, (8,), 3, backbone="mlp", hidden_sizes=[16])
        core = make_model("osfd", (8,), 3, backbone="mlp", hidden_sizes=[16])
        print("ok", len(FAMILIES), type(core).__name__)
    """)
    out = _run([python, "-c", script], cwd=away)
    assert out.stdout.startswith("ok")


def test_a_missing_extra_is_one_line_that_names_it(installed):
    python, away, _ = installed
    out = _run([python, "-m", "osfd_torchrl.train", "env=u_shape", "total_frames=300"], cwd=away, check=False)
    assert out.returncode == 2, out.stderr[-2000:]
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: env.kind=maze:") and "osfd_torchrl[maze]" in lines[0], \
        out.stderr
    out = _run([python, "-m", "osfd_torchrl.report", str(away)], cwd=away, check=False)
    assert out.returncode == 2 and "osfd_torchrl[report]" in out.stderr and "Traceback" not in out.stderr


def test_an_installed_wheel_trains_from_its_own_configs_outside_the_checkout(installed):
    python, away, wheel = installed
    out = _run([python, "-m", "osfd_torchrl.train", "env=smallGrid", "total_frames=300", "logger.progress=false",
                "hydra.run.dir=run_pacman"], cwd=away, timeout=600)
    assert (away / "run_pacman" / "eval.json").exists() and (away / "run_pacman" / "checkpoint.pt").exists()
    assert "learning_curve.png: matplotlib not installed" in out.stderr  # the report extra is missing: said
    _run([python, "-m", "pip", "install", "-q", f"{wheel}[maze]"], cwd=away, timeout=900)
    _run([python, "-m", "osfd_torchrl.train", "total_frames=300", "logger.progress=false",
          "hydra.run.dir=run_default"], cwd=away, timeout=600)  # the default job: OSFD-DQN on the U-shape maze
    assert (away / "run_default" / "eval.json").exists()
