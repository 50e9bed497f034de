#!/usr/bin/env python3
"""Records reference trajectories of Gymnasium's MuJoCo -v4 locomotion environments.

The parity test of the `sim` feature replays these through luc's own environments and requires
observations and rewards equal within 1e-6 and identical termination steps.

    scripts/native.sh mujoco assets          # the pinned mujoco 3.17.0 and gymnasium 1.4.0
    .native/venv/bin/python scripts/record_gymnasium.py fixtures/gymnasium/parity-v4.json

For each environment and episode: `reset(seed=episode)`, the state after the reset (qpos, qvel)
so that a replay can restore it exactly instead of re-deriving numpy's reset noise, then a fixed
action sequence (numpy PCG64 seeded by SEED + episode, uniform in the action bounds times the
episode's scale) until
termination or STEPS steps. Every float is written with repr(), which round-trips exactly.
"""
import json
import os
import sys
import tempfile

import gymnasium as gym
import mujoco
import numpy as np

ENVS = ["HalfCheetah-v4", "Hopper-v4", "Walker2d-v4"]
# (reset seed, action scale): full-range random actions make Hopper and Walker2d fall within
# ~20 steps (termination is tested); a tenth of the range keeps them up for the whole recording.
EPISODES = [(0, 1.0), (1, 0.1)]
STEPS = 150
SEED = 20261214


def record(name):
    env = gym.make(name)
    u = env.unwrapped
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    episodes = []
    for ep, scale in EPISODES:
        obs, _ = env.reset(seed=ep)
        qpos0, qvel0 = u.data.qpos.copy(), u.data.qvel.copy()
        rng = np.random.Generator(np.random.PCG64(SEED + ep))
        steps = []
        for t in range(STEPS):
            a = scale * rng.uniform(low, high)
            obs2, r, term, trunc, info = env.step(a)
            steps.append({
                "action": a.tolist(),
                "obs": np.asarray(obs2, dtype=np.float64).tolist(),
                "reward": float(r),
                "terminated": bool(term),
                "truncated": bool(trunc),
                "info": {k: float(v) for k, v in info.items() if np.isscalar(v)},
            })
            if term or trunc:
                break
        episodes.append({
            "reset_seed": ep,
            "action_seed": SEED + ep,
            "action_scale": scale,
            "initial_obs": np.asarray(obs, dtype=np.float64).tolist(),
            "qpos": qpos0.tolist(),
            "qvel": qvel0.tolist(),
            "steps": steps,
        })
    env.close()
    return {
        "frame_skip": u.frame_skip,
        "dt": u.dt,
        "model": os.path.basename(u.fullpath),
        "action_low": low.tolist(),
        "action_high": high.tolist(),
        "episodes": episodes,
    }


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: record_gymnasium.py OUT.json")
    out = sys.argv[1]
    data = {
        "format": "luc-gym-parity/1",
        "gymnasium": gym.__version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "episodes_per_env": len(EPISODES),
        "max_steps": STEPS,
        "envs": {name: record(name) for name in ENVS},
    }
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(out)), suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, separators=(",", ":"))
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, out)
    for name, e in data["envs"].items():
        lens = [len(ep["steps"]) for ep in e["episodes"]]
        print(f"{name}: episodes of {lens} steps")


if __name__ == "__main__":
    main()
