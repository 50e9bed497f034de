#!/usr/bin/env python3
"""An independent PyTorch implementation of luc's offline update, and a trainer around it.

This is the peer of `src/deep/agent.rs`, written from the same reference
(YangRui2015/RORL@c6040438b037, as restated in theory/deep-agent.md) without sharing code with it: RORL's batched Q-ensemble
(`ParallelizedEnsembleFlattenMLP`, one baddbmm per layer), the tanh-Gaussian actor, automatic
entropy tuning, RORL's policy and Q smoothing and OOD losses, SAC-N (those terms off), LUC's
penalty in either slot, and behaviour cloning; Adam from torch.optim; the update order
alpha -> actor -> critic -> soft target. It is used twice:

* `scripts/bench_update_torch.py` times its update (BENCHMARKS.md, the speed peer);
* `python scripts/torch_peer.py train --config CONFIG --dataset FILE --out DIR` trains it on a
  D4RL-layout file with a luc run configuration (`luc train --print-config ...`) and evaluates
  it on Gymnasium's `-v4` environments, writing `DIR/metrics.jsonl` in `luc train`'s schema
  (`"kind": "eval"` rows with `step`, `returns`, `normalized`, `mean_normalized`): the learning
  peer, which tells a bug in luc's agent from a budget too small for the method.

PBRL is not implemented here (luc's PBRL path is checked against its formulas in the unit tests).
"""

import argparse
import json
import math
import os
import sys
import time

import torch

# D4RL's reference returns (random, expert), as `src/data/mod.rs` has them.
REF = {
    "halfcheetah": (-280.178953, 12135.0),
    "hopper": (-20.272305, 3234.3),
    "walker2d": (1.629008, 4592.3),
}
GYM = {"halfcheetah": "HalfCheetah-v4", "hopper": "Hopper-v4", "walker2d": "Walker2d-v4"}


class Ensemble(torch.nn.Module):
    """K critics `(s, a) -> width^hidden -> 1`, RORL's initialisation."""

    def __init__(self, k, obs, act, width, hidden, mean, std, layer_norm=False):
        super().__init__()
        self.k = k
        self.layer_norm = layer_norm
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)
        ws, bs = [], []
        inp = obs + act
        for _ in range(hidden):
            bound = 1 / math.sqrt(inp)
            ws.append(torch.nn.Parameter(torch.empty(k, inp, width).uniform_(-bound, bound)))
            bs.append(torch.nn.Parameter(torch.full((k, 1, width), 0.1)))
            inp = width
        ws.append(torch.nn.Parameter(torch.empty(k, inp, 1).uniform_(-3e-3, 3e-3)))
        bs.append(torch.nn.Parameter(torch.empty(k, 1, 1).uniform_(-3e-3, 3e-3)))
        self.ws, self.bs = torch.nn.ParameterList(ws), torch.nn.ParameterList(bs)

    def forward(self, obs, act):
        x = torch.cat([(obs - self.mean) / (self.std + 1e-6), act], 1)
        h = x.unsqueeze(0).expand(self.k, *x.shape)
        for i, (w, b) in enumerate(zip(self.ws, self.bs)):
            h = torch.baddbmm(b, h, w)
            if i < len(self.ws) - 1:
                if self.layer_norm:  # luc's critic_layer_norm: no scale or shift, eps 1e-5
                    h = torch.nn.functional.layer_norm(h, (h.shape[-1],), eps=1e-5)
                h = torch.relu(h)
        return h.squeeze(-1)


def log_density(e, log_std, a):
    """The tanh-Gaussian's log-density of a = tanh(z), e = (z - mean) / std, summed over actions."""
    return (-0.5 * e * e - log_std - 0.5 * math.log(2 * math.pi)
            - torch.log(1 - a * a + 1e-6)).sum(-1)


class Policy(torch.nn.Module):
    """The tanh-Gaussian actor, rlkit's initialisation."""

    def __init__(self, obs, act, width, hidden, mean, std):
        super().__init__()
        self.register_buffer("mean_", mean)
        self.register_buffer("std_", std)
        layers, inp = [], obs
        for _ in range(hidden):
            lin = torch.nn.Linear(inp, width)
            torch.nn.init.uniform_(lin.weight, -1 / math.sqrt(width), 1 / math.sqrt(width))
            torch.nn.init.constant_(lin.bias, 0.1)
            layers.append(lin)
            inp = width
        self.hidden = torch.nn.ModuleList(layers)
        self.mu = torch.nn.Linear(inp, act)
        self.ls = torch.nn.Linear(inp, act)
        for lin in (self.mu, self.ls):
            torch.nn.init.uniform_(lin.weight, -1e-3, 1e-3)
            torch.nn.init.uniform_(lin.bias, -1e-3, 1e-3)

    def trunk(self, obs):
        h = (obs - self.mean_) / (self.std_ + 1e-6)
        for lin in self.hidden:
            h = torch.relu(lin(h))
        return self.mu(h), self.ls(h).clamp(-5.0, 2.0)

    def sample(self, obs):
        mean, log_std = self.trunk(obs)
        eps = torch.randn_like(mean)
        a = torch.tanh(mean + log_std.exp() * eps)
        return a, log_density(eps, log_std, a), mean, log_std

    def log_prob_of(self, obs, a):
        """log π(a|s) of given actions, z = atanh(a) with 1 ± a clamped to at least 1e-6."""
        mean, log_std = self.trunk(obs)
        z = 0.5 * torch.log((1 + a).clamp(min=1e-6) / (1 - a).clamp(min=1e-6))
        return log_density((z - mean) / log_std.exp(), log_std, a)

    def act(self, obs):
        with torch.no_grad():
            return torch.tanh(self.trunk(obs)[0])


def jeffrey(mp, lp, mq, lq):
    """KL(p||q) + KL(q||p) of diagonal Gaussians, summed over the last dimension."""
    d2 = (mp - mq) ** 2
    return (2 * torch.sinh(lp - lq) ** 2 + 0.5 * d2 * (torch.exp(-2 * lp) + torch.exp(-2 * lq))).sum(-1)


class Agent:
    """One agent of a luc run configuration (`src/deep/config.rs`'s fields)."""

    def __init__(self, cfg, obs, act, mean, std):
        self.c = cfg
        self.obs, self.act_dim = obs, act
        k, w, h = cfg["num_qs"], cfg["width"], cfg["hidden"]
        if not cfg["norm_input"]:
            mean, std = torch.zeros(obs), torch.full((obs,), 1 - 1e-6)
        self.unit = std if cfg["norm_input"] else torch.ones(obs)
        ln = cfg.get("critic_layer_norm", False)
        self.q = Ensemble(k, obs, act, w, h, mean, std, ln)
        self.qt = Ensemble(k, obs, act, w, h, mean, std, ln)
        for p in self.qt.parameters():
            p.requires_grad_(False)
        self.pi = Policy(obs, act, w, h, mean, std)
        self.log_alpha = torch.full((), float(cfg["log_alpha_init"]), requires_grad=True)
        self.oq = torch.optim.Adam(self.q.parameters(), lr=cfg["q_lr"])
        self.op = torch.optim.Adam(self.pi.parameters(), lr=cfg["policy_lr"])
        self.oa = torch.optim.Adam([self.log_alpha], lr=cfg["alpha_lr"])
        te = cfg.get("target_entropy")
        self.target_entropy = -float(act) if te is None else float(te)
        self.t = 0

    def noised(self, x, eps):
        n = self.c["num_samples"]
        delta = (torch.rand(n, x.shape[1]) - 0.5) * (2 * eps) * self.unit
        return (x.unsqueeze(1) + delta.unsqueeze(0)).reshape(-1, x.shape[1])

    def luc_penalty(self, u, nobs, done):
        l = self.c["luc"]
        n = self.c["num_samples"]
        with torch.no_grad():
            sn = self.noised(nobs, l["eps"])
            un = self.q(sn, self.pi.sample(sn)[0]).std(0)
            if l["mask_terminal"]:
                un = un * (1 - done.repeat_interleave(n, 0))
            return (1 - l["beta"]) * u + l["beta"] * self.c["gamma"] * un

    def beta_ood(self):
        c = self.c
        return max(c["q_ood_uncertainty_reg"] - c["q_ood_uncertainty_decay"] * self.t,
                   c["q_ood_uncertainty_reg_min"])

    def update(self, obs, act, rew, nobs, done):
        c = self.c
        n, bsz = c["num_samples"], obs.shape[0]
        out = {}
        if c["algo"] == "bc":
            loss = (torch.tanh(self.pi.trunk(obs)[0]) - act).pow(2).mean()
            self.op.zero_grad()
            loss.backward()
            self.op.step()
            self.t += 1
            return {"policy_loss": loss.item()}
        luc = c.get("luc") if c["algo"] == "luc" else None
        a, logp, mean, log_std = self.pi.sample(obs)
        alpha_loss = None
        if c["auto_alpha"]:
            alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        alpha = self.log_alpha.exp().detach()
        if self.t < c.get("policy_eval_start", 0):
            # RORL's behaviour-cloning warm-up: the data's likelihood in place of the critic,
            # for exactly policy_eval_start updates, as luc (RORL's 1-based counter: one fewer).
            policy_loss = (alpha * logp - self.pi.log_prob_of(obs, act)).mean()
        else:
            policy_loss = (alpha * logp - self.q(obs, a).amin(0)).mean()
        if c["policy_smooth_reg"] > 0 and c["policy_smooth_eps"] > 0:
            mh, lh = self.pi.trunk(self.noised(obs, c["policy_smooth_eps"]))
            j = jeffrey(mean.unsqueeze(1), log_std.unsqueeze(1),
                        mh.view(bsz, n, -1), lh.view(bsz, n, -1))
            policy_loss = policy_loss + c["policy_smooth_reg"] * j.amax(1).mean()
        with torch.no_grad():
            na, nlogp, _, _ = self.pi.sample(nobs)
            v = self.qt(nobs, na).amin(0)
            if not c["deterministic_backup"]:
                v = v - alpha * nlogp
            y = rew + c["gamma"] * (1 - done) * v
            if luc is not None and luc["slot"] == "reward-shaping" and luc["weight"] > 0:
                sh = self.noised(obs, luc["eps"])
                u = self.q(sh, self.pi.sample(sh)[0]).std(0)
                y = y - luc["weight"] * self.luc_penalty(u, nobs, done).view(bsz, n).mean(1)
            y = y.unsqueeze(0)
        qsa = self.q(obs, act)
        q_loss = ((qsa - y) ** 2).mean(1).sum()
        out["td"] = q_loss.detach()
        if c["q_smooth_reg"] > 0 and c["q_smooth_eps"] > 0:
            qh = self.q(self.noised(obs, c["q_smooth_eps"]), act.repeat_interleave(n, 0))
            delta = qh.view(-1, bsz, n) - qsa.unsqueeze(2)
            tau = c["q_smooth_tau"]
            rho = (1 - tau) * torch.relu(delta) ** 2 + tau * torch.relu(-delta) ** 2
            q_loss = q_loss + c["q_smooth_reg"] * rho.mean(0).amax(1).mean()
        beta_ood = self.beta_ood()
        if c["q_ood_reg"] > 0 and beta_ood > 0:
            so = self.noised(obs, c["q_ood_eps"])
            with torch.no_grad():
                ao = self.pi.sample(so)[0]
            qo = self.q(so, ao)
            u = qo.detach().std(0)
            if luc is not None and luc["slot"] == "ood-target" and luc["beta"] > 0:
                u = self.luc_penalty(u, nobs, done)
            out["ood_u"] = u.mean()
            q_loss = q_loss + c["q_ood_reg"] * ((qo - (qo - beta_ood * u).detach()) ** 2).mean()
        out.update(q_loss=q_loss.detach(), policy_loss=policy_loss.detach(), alpha=alpha,
                   q_data=qsa.detach().mean())
        # Every value in one read-back, as the Rust agent does for its NaN check.
        out = dict(zip(out, torch.stack(list(out.values())).tolist()))
        if not all(math.isfinite(x) for x in out.values()):
            raise SystemExit(f"step {self.t}: a loss is not finite: {out}")
        if alpha_loss is not None:
            self.oa.zero_grad()
            alpha_loss.backward()
            self.oa.step()
        self.op.zero_grad()
        policy_loss.backward()
        self.op.step()
        self.oq.zero_grad()
        q_loss.backward()
        self.oq.step()
        with torch.no_grad():
            for tp, p in zip(self.qt.parameters(), self.q.parameters()):
                tp.mul_(1 - c["tau"]).add_(p * c["tau"])
        self.t += 1
        return out


def load_dataset(path):
    """D4RL's qlearning_dataset (successor observations[i+1]; timeout rows and the last dropped)."""
    import h5py
    import numpy as np

    with h5py.File(path, "r") as f:
        o = np.asarray(f["observations"], dtype=np.float32)
        a = np.asarray(f["actions"], dtype=np.float32)
        r = np.asarray(f["rewards"], dtype=np.float32)
        term = np.asarray(f["terminals"], dtype=bool)
        tout = np.asarray(f["timeouts"], dtype=bool)
    keep = np.nonzero(~tout[:-1])[0]
    t = lambda x: torch.from_numpy(np.ascontiguousarray(x))
    return t(o), t(a), t(r), t(term.astype(np.float32)), t(keep)


def evaluate(env_name, pi, episodes, seed):
    import gymnasium as gym

    env = gym.make(GYM[env_name])
    lo, hi = REF[env_name]
    rets = []
    for k in range(episodes):
        ob, _ = env.reset(seed=seed + k)
        ret, done = 0.0, False
        while not done:
            a = pi.act(torch.as_tensor(ob, dtype=torch.float32).unsqueeze(0))[0].numpy()
            ob, r, term, trunc, _ = env.step(a)
            ret += float(r)
            done = term or trunc
        rets.append(ret)
    norm = [100 * (x - lo) / (hi - lo) for x in rets]
    m = sum(norm) / len(norm)
    return {"returns": rets, "normalized": norm, "mean_return": sum(rets) / len(rets),
            "mean_normalized": m,
            "std_normalized": math.sqrt(sum((x - m) ** 2 for x in norm) / len(norm))}


def train(args):
    cfg = json.load(open(args.config))
    torch.set_num_threads(args.threads)
    torch.manual_seed(cfg["seed"] if args.seed is None else args.seed)
    obs, act, rew, done, keep = load_dataset(args.dataset)
    ko = obs[keep].double()
    mean, std = ko.mean(0).float(), ko.std(0, unbiased=False).float()
    del ko
    ag = Agent(cfg, obs.shape[1], act.shape[1], mean, std)
    steps = args.steps or cfg["steps"]
    every = args.eval_every or cfg["eval_every"]
    os.makedirs(args.out, exist_ok=True)
    log = open(os.path.join(args.out, "metrics.jsonl"), "w")
    json.dump(cfg, open(os.path.join(args.out, "config.json"), "w"), indent=1)
    t0, window = time.perf_counter(), []
    for t in range(1, steps + 1):
        i = keep[torch.randint(len(keep), (cfg["batch_size"],))]
        window.append(ag.update(obs[i], act[i], rew[i], obs[i + 1], done[i]))
        if t % cfg["log_every"] == 0:
            row = {k: sum(w.get(k, 0.0) for w in window) / len(window) for k in window[-1]}
            row.update(kind="train", step=t, updates_per_s=t / (time.perf_counter() - t0))
            log.write(json.dumps(row) + "\n")
            log.flush()
            window = []
        if t % every == 0 or t == steps:
            ev = evaluate(cfg["env"], ag.pi, args.eval_episodes or cfg["eval_episodes"], 1000 * t)
            ev.update(kind="eval", step=t)
            log.write(json.dumps(ev) + "\n")
            log.flush()
            print(f"step {t}: return {ev['mean_return']:.1f}, normalised {ev['mean_normalized']:.1f}"
                  f" ({t / (time.perf_counter() - t0):.1f} upd/s)", file=sys.stderr, flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    tr = sub.add_parser("train", help="train on a D4RL-layout file with a luc configuration")
    tr.add_argument("--config", required=True, help="a luc run configuration (JSON)")
    tr.add_argument("--dataset", required=True)
    tr.add_argument("--out", required=True)
    tr.add_argument("--steps", type=int, help="default: the configuration's")
    tr.add_argument("--eval-every", type=int, help="default: the configuration's")
    tr.add_argument("--eval-episodes", type=int, help="default: the configuration's")
    tr.add_argument("--seed", type=int, help="torch's seed (default: the configuration's)")
    tr.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    if args.cmd == "train":
        train(args)


if __name__ == "__main__":
    main()
