#!/usr/bin/env python3
"""Steps/s of Gymnasium's -v4 environments and of raw mujoco.mj_step (x frame skip), the peers of
benches/sim.rs, on the same machine:  .native/venv/bin/python scripts/bench_gymnasium.py"""
import time
import warnings

import gymnasium as gym
import mujoco
import numpy as np

warnings.filterwarnings("ignore")
STEPS = 20000
for name in ["HalfCheetah-v4", "Hopper-v4", "Walker2d-v4"]:
    env = gym.make(name)
    env.reset(seed=0)
    n = env.action_space.shape[0]
    acts = [0.1 * ((np.arange(n) + t) % 7 / 3.0 - 1.0) for t in range(STEPS)]
    t0 = time.perf_counter()
    for t in range(STEPS):
        _, _, term, trunc, _ = env.step(acts[t])
        if term or trunc:
            env.reset(seed=t)
    gym_rate = STEPS / (time.perf_counter() - t0)
    u = env.unwrapped
    m, d = u.model, mujoco.MjData(u.model)
    t0 = time.perf_counter()
    for _ in range(STEPS * u.frame_skip):
        mujoco.mj_step(m, d)
    raw = STEPS * u.frame_skip / (time.perf_counter() - t0)
    print(f"{name}: gymnasium {gym_rate:,.0f} env steps/s; raw mj_step {raw:,.0f}/s = {raw / u.frame_skip:,.0f} env steps/s (frame skip {u.frame_skip})")
