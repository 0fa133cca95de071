"""The CUDA path: acting and training step of every model family at batch 1, 64 and 1024, then short
``algo=dqn`` and ``algo=ppo`` jobs with ``device=cuda``.

Part 1, as ``bench_acting.py`` measures on the CPU (the model alone, state keys already in the
tensordict, weights scaled for lively firing): acting = one step-mode call under ``torch.no_grad()``;
training = forward + backward of a ``[batch, 1]`` replay sample in recurrent mode. On CUDA the spiking
cores run the reference path (the C++ kernel takes CPU float32 tensors only). Timing is synchronized:
``torch.cuda.synchronize()`` before the clock starts and before it stops, so each figure is the
whole work of the calls, not their launch; interleaved rounds, the best round reported.

Part 2: ``osfd_torchrl.train.train`` on the default DQN job (OSFD, Maze-U-shape, 16 boards) and on
PPO (OSFD, Maze-U-shape, 8 boards x 128 steps), ``device=cuda``: the networks, losses and replay
storage on the GPU, the envs on the CPU. Prints frames per second of training (collection and
updates, the final evaluation excluded); ``--baseline`` runs each job with ``device=cpu`` too.

On a machine without CUDA it prints one line saying so and exits 0. ``--device cpu`` runs the same
measurements on the CPU (a baseline, or a check of this script on a machine without a GPU).
Machine-readable lines at the end:

    step family=osfd batch=64 acting_us=123.4 training_us=456.7 device=cuda
    job algo=dqn device=cuda frames=20000 seconds=41.2 frames_per_s=485.4

Usage: python benchmarks/bench_gpu.py [--batches 1 64 1024] [--frames-dqn 20000] [--frames-ppo 16384]
       [--baseline] [--skip-steps] [--skip-jobs] [--device cuda|cuda:N|cpu]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import torch
from bench_acting import LABELS, lively_models, step_cases  # benchmarks/ is on the path as a script

from osfd_torchrl import FAMILIES
from osfd_torchrl.training.config import compose_config

ROOT = Path(__file__).resolve().parents[1]


def synchronize(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timer(fn, iters: int, device: torch.device) -> float:
    """Microseconds per call, the device's queued work included."""
    synchronize(device)
    start = time.perf_counter()
    for _ in range(iters):
        fn()
    synchronize(device)
    return (time.perf_counter() - start) / iters * 1e6


def step_benchmark(args, device: torch.device) -> dict[tuple[str, int, str], float]:
    torch.manual_seed(0)
    models = lively_models((args.obs,), args.hidden, device=device)
    cases = step_cases(models, args.batches, (args.obs,), device)

    iters = {}
    for fam, batch, mode, fn in cases:  # warm up (CUDA context, cuBLAS handles, caching allocator) and size
        for _ in range(10):
            fn()
        once = timer(fn, 10, device)
        iters[(fam, batch, mode)] = max(10, int(args.budget_ms * 1e3 / max(once, 1.0)))
    samples = {(f, b, m): [] for f, b, m, _ in cases}
    for _ in range(args.rounds):
        for fam, batch, mode, fn in cases:
            samples[(fam, batch, mode)].append(timer(fn, iters[(fam, batch, mode)], device))
    best = {k: min(v) for k, v in samples.items()}

    print(f"\nstep timings on {device_label(device)}: obs={args.obs} hidden={args.hidden} rounds={args.rounds}"
          "  (microseconds per call, synchronized, best of rounds)")
    header = "".join(f"{f'b={b} act':>13}{f'b={b} train':>14}" for b in args.batches)
    print(f"{'family':<12}{header}")
    for fam in FAMILIES:
        print(f"{LABELS.get(fam, fam):<12}" + "".join(f"{best[(fam, b, 'acting')]:>13.1f}"
                                                      f"{best[(fam, b, 'training')]:>14.1f}" for b in args.batches))
    return best


JOBS = {
    "dqn": lambda frames: ["algo=dqn", "model=osfd", "env=u_shape", f"total_frames={frames}"],
    "ppo": lambda frames: ["algo=ppo", "model=osfd", "env=u_shape", f"total_frames={frames}"],
}


def run_job(algo: str, frames: int, device: str, eval_episodes: int) -> dict:
    from osfd_torchrl.train import train

    cfg = compose_config(*JOBS[algo](frames), f"device={device}", "logger.progress=false",
                         "checkpoint.interval=0", f"eval.episodes={eval_episodes}")
    with tempfile.TemporaryDirectory(prefix=f"bench_gpu_{algo}_") as run_dir:
        result = train(cfg, Path(run_dir))
    seconds = float(result["wall_time"])  # collection and updates (the final evaluation not included)
    return {"algo": algo, "device": device, "frames": int(result["frames"]), "seconds": seconds,
            "frames_per_s": result["frames"] / max(seconds, 1e-9), "return": result["mean"]}


def device_label(device: torch.device) -> str:
    if device.type == "cuda":
        return f"{device} ({torch.cuda.get_device_name(device)})"
    return f"cpu ({torch.get_num_threads()} threads)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda", help="cuda, cuda:N, or cpu (a baseline / a check of the script)")
    parser.add_argument("--obs", type=int, default=32)
    parser.add_argument("--hidden", type=int, nargs="+", default=[512, 512])
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--budget-ms", type=float, default=100.0, help="time per measurement")
    parser.add_argument("--frames-dqn", type=int, default=20_000)
    parser.add_argument("--frames-ppo", type=int, default=16_384)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--baseline", action="store_true", help="run the jobs with device=cpu too")
    parser.add_argument("--skip-steps", action="store_true")
    parser.add_argument("--skip-jobs", action="store_true")
    args = parser.parse_args()

    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        print(f"bench_gpu: CUDA is not available on this machine (torch {torch.__version__}, CUDA build "
              f"{torch.version.cuda or 'none'}): nothing measured")
        return 0
    torch.set_num_threads(1)
    if device.type == "cuda":
        print(f"torch {torch.__version__}, CUDA {torch.version.cuda}, {device_label(device)}")

    steps = {} if args.skip_steps else step_benchmark(args, device)
    jobs = []
    if not args.skip_jobs:
        print()
        for algo, frames in (("dqn", args.frames_dqn), ("ppo", args.frames_ppo)):
            for dev in (str(device), *(["cpu"] if args.baseline and device.type != "cpu" else [])):
                job = run_job(algo, frames, dev, args.eval_episodes)
                jobs.append(job)
                print(f"{algo} on {dev}: {job['frames']} frames in {job['seconds']:.1f} s = "
                      f"{job['frames_per_s']:.0f} frames/s (eval return {job['return']:.3f})", flush=True)

    print()
    for (fam, batch, mode), us in steps.items():
        if mode == "acting":
            print(f"step family={fam} batch={batch} acting_us={us:.1f} "
                  f"training_us={steps[(fam, batch, 'training')]:.1f} device={device}")
    for job in jobs:
        print(f"job algo={job['algo']} device={job['device']} frames={job['frames']} seconds={job['seconds']:.2f} "
              f"frames_per_s={job['frames_per_s']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
