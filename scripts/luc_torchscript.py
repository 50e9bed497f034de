"""luc's TorchScript contract, as a wrapper any actor and critic ensemble fit into.

    from luc_torchscript import LucPolicyCritic
    m = LucPolicyCritic(actor, [q1, q2, ...], env="Hopper-v4", gamma=0.99, obs_dim=11, act_dim=3)
    torch.jit.script(m).save("model.pt")       # then: luc certify model.pt --dataset ...

``actor(obs) -> (mean, log_std)`` (the tanh-Gaussian before the tanh) and each
``critic(obs, act) -> Q`` (shape [B] or [B, 1]) must be scriptable modules; the action luc
simulates is ``tanh(mean + exp(log_std) * eps)`` in [-1, 1]. docs/formats.md, "A TorchScript
policy", states the contract; luc checks every output's shape and finiteness.
"""

from typing import List, Tuple

import torch
from torch import Tensor, nn


class LucPolicyCritic(nn.Module):
    def __init__(self, actor: nn.Module, critics: List[nn.Module], env: str, gamma: float,
                 obs_dim: int, act_dim: int, log_std_min: float = -5.0, log_std_max: float = 2.0):
        super().__init__()
        self.actor, self.critics = actor, nn.ModuleList(critics)
        self._env, self._gamma, self._obs_dim, self._act_dim = env, gamma, obs_dim, act_dim
        self._lo, self._hi = log_std_min, log_std_max

    @torch.jit.export
    def pi_params(self, obs: Tensor) -> Tuple[Tensor, Tensor]:
        mean, log_std = self.actor(obs)
        return mean, log_std.clamp(self._lo, self._hi)

    @torch.jit.export
    def q_all(self, obs: Tensor, act: Tensor) -> Tensor:
        qs: List[Tensor] = []
        for q in self.critics:
            qs.append(q(obs, act).reshape(-1))
        return torch.stack(qs)  # [K, B]

    @torch.jit.export
    def env(self) -> str:
        return self._env

    @torch.jit.export
    def gamma(self) -> float:
        return self._gamma

    @torch.jit.export
    def obs_dim(self) -> int:
        return self._obs_dim

    @torch.jit.export
    def act_dim(self) -> int:
        return self._act_dim

    def forward(self, obs: Tensor) -> Tensor:
        return torch.tanh(self.pi_params(obs)[0])
