#!/usr/bin/env python3
"""Env steps/s of Gymnasium's -v4 environments and of raw mujoco.mj_step (x frame skip) on the same
environment's own model and data, the Python peers of benches/sim.rs:

    .native/venv/bin/python scripts/bench_gymnasium.py

Both run the segments benches/sim.rs runs, REPS times: segment i of N (N = 8) is env.reset(seed=i),
then 1000 steps, step t applying action a_t (the same small periodic actions), an episode that
terminates or truncates followed by env.reset(seed=k*N + i) for its k-th successor (the seeds of
luc's VecEnv; the reset noise itself is numpy's, so the trajectories are like luc's, not equal).

- gymnasium: env.step(a_t) through gym.make's wrappers (TimeLimit etc.), as a user would.
- python raw: the same segments on env.unwrapped.model/data without the environment layer: per env
  step `data.ctrl[:] = a_t; mujoco.mj_step(model, data, nstep=frame_skip)`, and the same
  env.reset(seed=...) after exactly the steps where the gymnasium run reset (recorded from it). It
  leaves out Gymnasium's mj_rnePostConstraint, reward, health test, observation and wrappers. The
  script checks that every segment ends in the gymnasium run's bit-identical (qpos, qvel), i.e.
  both simulate the same physics.
"""
import time
import warnings

import gymnasium as gym
import mujoco
import numpy as np

warnings.filterwarnings("ignore")
STEPS = 1000
N = 8
REPS = 3


def action(n, t):
    return 0.1 * ((np.arange(n) + t) % 7 / 3.0 - 1.0)


for name in ["HalfCheetah-v4", "Hopper-v4", "Walker2d-v4"]:
    env = gym.make(name)
    u = env.unwrapped
    m, d, fs = u.model, u.data, u.frame_skip
    acts = [action(env.action_space.shape[0], t) for t in range(STEPS)]

    def gym_segment(i):
        env.reset(seed=i)
        resets, episode = {}, 0
        for t in range(STEPS):
            _, _, term, trunc, _ = env.step(acts[t])
            if term or trunc:
                episode += 1
                resets[t] = episode * N + i
                env.reset(seed=resets[t])
        return resets

    def raw_segment(i, resets):
        env.reset(seed=i)
        for t in range(STEPS):
            d.ctrl[:] = acts[t]
            mujoco.mj_step(m, d, nstep=fs)
            if t in resets:
                env.reset(seed=resets[t])

    schedules = []
    for i in range(N):
        schedules.append(gym_segment(i))
        end = (d.qpos.copy(), d.qvel.copy())
        raw_segment(i, schedules[i])
        assert np.array_equal(d.qpos, end[0]) and np.array_equal(d.qvel, end[1]), (name, i)

    t0 = time.perf_counter()
    for _ in range(REPS):
        for i in range(N):
            gym_segment(i)
    gym_rate = REPS * N * STEPS / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for _ in range(REPS):
        for i in range(N):
            raw_segment(i, schedules[i])
    raw = REPS * N * STEPS / (time.perf_counter() - t0)
    print(
        f"{name}: gymnasium {gym_rate:,.0f} env steps/s; python raw mj_step {raw * fs:,.0f}/s"
        f" = {raw:,.0f} env steps/s (frame skip {fs}; {N} segments of {STEPS} steps,"
        f" {sum(len(s) for s in schedules)} resets)"
    )
