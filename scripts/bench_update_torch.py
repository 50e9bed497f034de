#!/usr/bin/env python3
"""The peer of `benches/deep.rs`: the same offline update (SAC-N, RORL, LUC) in PyTorch eager.

The update is `scripts/torch_peer.py`'s `Agent` (an independent implementation of
`src/deep/agent.rs`), here with the shapes and terms of the `benchmark` preset on hopper-medium:
K = 10 members as one batched ensemble (baddbmm per layer, as RORL's
ParallelizedEnsembleFlattenMLP), 3 x 256 hidden layers, batch 256, n = 20 perturbed copies per
state, RORL's hopper-medium weights with beta_ood held at 2, LUC's next-state term in the OOD
pseudo-target; Adam from torch.optim with PyTorch's defaults; the update order
alpha -> actor -> critic -> soft target. Every loss is read back each update (one transfer), as
the Rust agent does for its NaN check.

Usage: bench_update_torch.py --algo rorl --updates 20 --warmup 3 --threads 2
Prints one JSON object: {"algo", "updates", "seconds", "updates_per_s", "threads", "torch"}.
"""

import argparse
import json
import os
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from torch_peer import Agent  # noqa: E402

OBS, ACT, BATCH = 11, 3, 256


def config(algo):
    rorl = algo in ("rorl", "luc")
    return {
        "algo": algo, "num_qs": 10, "width": 256, "hidden": 3, "batch_size": BATCH,
        "gamma": 0.99, "tau": 5e-3, "policy_lr": 3e-4, "q_lr": 3e-4, "alpha_lr": 3e-4,
        "auto_alpha": True, "log_alpha_init": 0.0, "target_entropy": None, "norm_input": True,
        "deterministic_backup": False, "num_samples": 20,
        "policy_smooth_eps": 0.005, "policy_smooth_reg": 0.1 if rorl else 0.0,
        "q_smooth_eps": 0.005, "q_smooth_reg": 1e-4 if rorl else 0.0, "q_smooth_tau": 0.2,
        "q_ood_eps": 0.01, "q_ood_reg": 0.5 if rorl else 0.0,
        "q_ood_uncertainty_reg": 2.0, "q_ood_uncertainty_reg_min": 2.0,
        "q_ood_uncertainty_decay": 0.0,
        "luc": {"slot": "ood-target", "beta": 0.5, "weight": 0.0, "eps": 0.01,
                "mask_terminal": True},
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--algo", choices=["sac-n", "rorl", "luc"], required=True)
    ap.add_argument("--updates", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    ag = Agent(config(args.algo), OBS, ACT, torch.full((OBS,), 0.1), torch.full((OBS,), 1.5))
    obs, nobs = torch.randn(BATCH, OBS), torch.randn(BATCH, OBS)
    act = torch.rand(BATCH, ACT) * 1.8 - 0.9
    rew = torch.randn(BATCH)
    done = (torch.rand(BATCH) < 0.05).float()
    for _ in range(args.warmup):
        ag.update(obs, act, rew, nobs, done)
    t0 = time.perf_counter()
    for _ in range(args.updates):
        ag.update(obs, act, rew, nobs, done)
    dt = time.perf_counter() - t0
    print(json.dumps({
        "algo": args.algo,
        "updates": args.updates,
        "seconds": dt,
        "updates_per_s": args.updates / dt,
        "threads": torch.get_num_threads(),
        "torch": torch.__version__,
    }))


if __name__ == "__main__":
    main()
