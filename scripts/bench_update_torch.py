#!/usr/bin/env python3
"""The peer of `benches/deep.rs`: the same offline update (SAC-N, RORL, LUC) in PyTorch eager.

Same shapes and terms as `src/deep/agent.rs` with the `benchmark` preset on hopper-medium:
K = 10 members as one batched ensemble (baddbmm per layer, as RORL's
ParallelizedEnsembleFlattenMLP), 3 x 256 hidden layers, batch 256, n = 20 perturbed copies per
state, RORL's hopper-medium weights, LUC's next-state term in the OOD pseudo-target; Adam from
torch.optim with PyTorch's defaults; the update order alpha -> actor -> critic -> soft target.
Every loss is read back (`.item()`) each update, as the Rust agent does for its NaN check.

Usage: bench_update_torch.py --algo rorl --updates 20 --warmup 3 --threads 2
Prints one JSON object: {"algo", "updates", "seconds", "updates_per_s", "threads", "torch"}.
"""

import argparse
import json
import math
import time

import torch

OBS, ACT, K, WIDTH, HIDDEN, BATCH, N = 11, 3, 10, 256, 3, 256, 20
GAMMA, TAU = 0.99, 5e-3
EPS_P, BETA_P, EPS_Q, BETA_Q, QTAU = 0.005, 0.1, 0.005, 1e-4, 0.2
EPS_OOD, W_OOD, BETA_OOD = 0.01, 0.5, 2.0
LUC_BETA, LUC_EPS = 0.5, 0.01


class Ensemble(torch.nn.Module):
    def __init__(self, mean, std):
        super().__init__()
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)
        ws, bs = [], []
        inp = OBS + ACT
        for _ in range(HIDDEN):
            ws.append(torch.nn.Parameter(torch.empty(K, inp, WIDTH).uniform_(-1 / math.sqrt(inp), 1 / math.sqrt(inp))))
            bs.append(torch.nn.Parameter(torch.full((K, 1, WIDTH), 0.1)))
            inp = WIDTH
        ws.append(torch.nn.Parameter(torch.empty(K, inp, 1).uniform_(-3e-3, 3e-3)))
        bs.append(torch.nn.Parameter(torch.empty(K, 1, 1).uniform_(-3e-3, 3e-3)))
        self.ws, self.bs = torch.nn.ParameterList(ws), torch.nn.ParameterList(bs)

    def forward(self, obs, act):
        x = torch.cat([(obs - self.mean) / (self.std + 1e-6), act], 1)
        h = x.unsqueeze(0).expand(K, *x.shape)
        for i, (w, b) in enumerate(zip(self.ws, self.bs)):
            h = torch.baddbmm(b, h, w)
            if i < len(self.ws) - 1:
                h = torch.relu(h)
        return h.squeeze(-1)


class Policy(torch.nn.Module):
    def __init__(self, mean, std):
        super().__init__()
        self.register_buffer("mean_", mean)
        self.register_buffer("std_", std)
        layers, inp = [], OBS
        for _ in range(HIDDEN):
            lin = torch.nn.Linear(inp, WIDTH)
            torch.nn.init.uniform_(lin.weight, -1 / math.sqrt(WIDTH), 1 / math.sqrt(WIDTH))
            torch.nn.init.constant_(lin.bias, 0.1)
            layers.append(lin)
            inp = WIDTH
        self.hidden = torch.nn.ModuleList(layers)
        self.mu = torch.nn.Linear(inp, ACT)
        self.ls = torch.nn.Linear(inp, ACT)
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
        z = mean + log_std.exp() * eps
        a = torch.tanh(z)
        logp = (-0.5 * eps * eps - log_std - 0.5 * math.log(2 * math.pi) - torch.log(1 - a * a + 1e-6)).sum(-1)
        return a, logp, mean, log_std


def noised(x, eps, unit):
    u = torch.rand(N, x.shape[1])
    delta = (u - 0.5) * (2 * eps) * unit
    return (x.unsqueeze(1) + delta.unsqueeze(0)).reshape(-1, x.shape[1])


class Agent:
    def __init__(self, algo):
        self.algo = algo
        mean, std = torch.full((OBS,), 0.1), torch.full((OBS,), 1.5)
        self.unit = std
        self.q = Ensemble(mean, std)
        self.qt = Ensemble(mean, std)
        for p in self.qt.parameters():
            p.requires_grad_(False)
        self.pi = Policy(mean, std)
        self.log_alpha = torch.zeros((), requires_grad=True)
        self.oq = torch.optim.Adam(self.q.parameters(), lr=3e-4)
        self.op = torch.optim.Adam(self.pi.parameters(), lr=3e-4)
        self.oa = torch.optim.Adam([self.log_alpha], lr=3e-4)

    def update(self, obs, act, rew, nobs, done):
        rorl = self.algo in ("rorl", "luc")
        alpha = self.log_alpha.exp().detach()
        a, logp, mean, log_std = self.pi.sample(obs)
        alpha_loss = -(self.log_alpha * (logp.detach() - ACT)).mean()
        policy_loss = (alpha * logp - self.q(obs, a).amin(0)).mean()
        if rorl:
            mh, lh = self.pi.trunk(noised(obs, EPS_P, self.unit))
            mh, lh = mh.view(BATCH, N, ACT), lh.view(BATCH, N, ACT)
            mu, ls = mean.unsqueeze(1), log_std.unsqueeze(1)
            d2 = (mu - mh) ** 2
            jeffrey = (2 * torch.sinh(ls - lh) ** 2 + 0.5 * d2 * (torch.exp(-2 * ls) + torch.exp(-2 * lh))).sum(-1)
            policy_loss = policy_loss + BETA_P * jeffrey.amax(1).mean()
        with torch.no_grad():
            na, nlogp, _, _ = self.pi.sample(nobs)
            y = (rew + GAMMA * (1 - done) * (self.qt(nobs, na).amin(0) - alpha * nlogp)).unsqueeze(0)
        qsa = self.q(obs, act)
        q_loss = ((qsa - y) ** 2).mean(1).sum()
        if rorl:
            sh = noised(obs, EPS_Q, self.unit)
            qh = self.q(sh, act.repeat_interleave(N, 0)).view(K, BATCH, N)
            delta = qh - qsa.unsqueeze(2)
            rho = (1 - QTAU) * torch.relu(delta) ** 2 + QTAU * torch.relu(-delta) ** 2
            q_loss = q_loss + BETA_Q * rho.mean(0).amax(1).mean()
            so = noised(obs, EPS_OOD, self.unit)
            with torch.no_grad():
                ao = self.pi.sample(so)[0]
            qo = self.q(so, ao)
            u = qo.detach().std(0)
            if self.algo == "luc":
                with torch.no_grad():
                    sn = noised(nobs, LUC_EPS, self.unit)
                    un = self.q(sn, self.pi.sample(sn)[0]).std(0)
                    un = un * (1 - done.repeat_interleave(N, 0))
                    u = (1 - LUC_BETA) * u + LUC_BETA * GAMMA * un
            target = (qo - BETA_OOD * u).detach()
            q_loss = q_loss + W_OOD * ((qo - target) ** 2).mean()
        vals = torch.stack([q_loss.detach(), policy_loss.detach(), alpha_loss.detach()]).tolist()
        assert all(math.isfinite(v) for v in vals)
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
                tp.mul_(1 - TAU).add_(p * TAU)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--algo", choices=["sac-n", "rorl", "luc"], required=True)
    ap.add_argument("--updates", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    ag = Agent(args.algo)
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
