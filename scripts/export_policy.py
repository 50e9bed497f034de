#!/usr/bin/env python3
"""Convert a trained offline-RL policy into luc's ``luc-policy-critic/1`` file, for ``luc certify``.

A ``luc-policy-critic/1`` file (docs/formats.md, "A policy to certify") is a safetensors file
holding a tanh-Gaussian actor and a critic ensemble, and nothing else: no optimiser state, no
target critics, no training configuration. This script writes one from three sources:

``corl CKPT.pt --env ENV --gamma G [--max-action M] -o OUT.safetensors``
    A CORL checkpoint (github.com/tinkoff-ai/CORL, ``algorithms/offline/sac_n.py`` and
    ``edac.py``): the ``torch.save(trainer.state_dict())`` dict with the keys ``actor``,
    ``critic``, ``target_critic``, ``log_alpha`` and the optimisers'. Only ``actor`` (``trunk.*``,
    ``mu.*``, ``log_sigma.*``) and ``critic`` (the ``VectorizedCritic``'s ``critic.*``) are read;
    the depth, the widths and the number of critics come from the tensors' shapes. The discount
    and ``max_action`` live only in CORL's ``config.yaml``, hence the flags (luc certifies only
    actors whose bounds are the environment's, ``max_action`` 1). The file is read with
    ``torch.load(weights_only=True)``: no code in it runs.

``modules FILE.pt --env ENV --gamma G -o OUT.safetensors``
    Plain PyTorch modules: FILE.pt is ``torch.save({"actor_trunk": nn.Sequential, "mean":
    nn.Linear, "log_std": nn.Linear, "critics": [nn.Sequential, ...]})`` of whole modules, with
    the optional keys ``obs_mean``, ``obs_std`` (tensors; both networks then see
    ``(obs - obs_mean) / (obs_std + obs_norm_eps)``), ``obs_norm_eps`` (default 1e-6),
    ``log_std_min``, ``log_std_max`` (the clamp of ``log_std``, default -5 and 2) and
    ``max_action`` (default 1; the action is ``tanh(z) * max_action``). The Sequentials hold only
    ``nn.Linear`` and ``nn.ReLU``, alternating: the trunk ends with a ReLU, each critic with a
    Linear of one output, and its input is ``torch.cat([obs, act], -1)``. The file is read with
    ``torch.load(weights_only=False)``, which runs whatever code the pickle holds: convert only
    files you trust. From Python (a notebook), call :func:`export_modules` on the modules
    themselves::

        import sys; sys.path.insert(0, "scripts")
        from export_policy import export_modules
        export_modules(trunk, mean, log_std, [q1, q2], env="Hopper-v4", gamma=0.99,
                       out="policy.safetensors", obs_mean=mu, obs_std=sigma)

``luc-agent CKPT.safetensors -o OUT.safetensors``
    luc's own ``luc-agent/1`` checkpoint (``luc train``): the online critic ensemble ``q.*``, the
    actor ``pi.*`` and the normalisation statistics; the environment, the discount, the widths
    and the critics' LayerNorm come from its header. The target ensemble, ``log_alpha`` and the
    Adam moments are dropped.

Every converter computes the file's ``probe`` (what the networks output on 8 fixed inputs:
observations ~ N(0, 1), actions ~ U(-1, 1), float32) from the source model as loaded, in the
source's own orientation; ``luc certify`` recomputes it from the file's tensors and so catches a
weight stored the wrong way round. Before the output is put in place, the written file is read
back and evaluated on the probe by an independent forward pass (NumPy, float64, written from the
layout's specification); a disagreement larger than 1e-5 * (1 + |value|) is an error and leaves no
output. The output is written atomically (a temporary file in the same folder, then renamed).

Exit status: 0 on success; 2 on any error, with a one-line message on standard error naming the
file and the key or module at fault.

Needs Python >= 3.10 with torch, numpy and safetensors (``scripts/native.sh torch`` installs
them into ``.native/venv``).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch
from torch import nn
import torch.nn.functional as F

try:
    from safetensors import safe_open
    from safetensors.torch import save_file
except ImportError:  # pragma: no cover - an environment problem, said plainly
    sys.stderr.write(
        "error: the Python package `safetensors` is missing (scripts/native.sh torch installs it "
        "into .native/venv)\n"
    )
    sys.exit(2)

FORMAT = "luc-policy-critic/1"
AGENT_FORMAT = "luc-agent/1"
TOOL = "scripts/export_policy.py"

#: The environments luc simulates: Gymnasium id -> (obs_dim, act_dim).
ENVS: dict[str, tuple[int, int]] = {
    "Hopper-v4": (11, 3),
    "HalfCheetah-v4": (17, 6),
    "Walker2d-v4": (17, 6),
}
#: luc's own environment names (``luc-agent/1`` configurations) -> Gymnasium ids.
LUC_ENVS = {"hopper": "Hopper-v4", "halfcheetah": "HalfCheetah-v4", "walker2d": "Walker2d-v4"}

#: The probe: PROBE_SIZE inputs drawn from a generator seeded with PROBE_SEED.
PROBE_SIZE = 8
PROBE_SEED = 20240607
#: The self-check's tolerance: |written - source| <= SELF_CHECK_TOL * (1 + |source|).
SELF_CHECK_TOL = 1e-5
#: LayerNorm's epsilon in luc's critics (PyTorch's default, `src/deep/nets.rs`).
LAYER_NORM_EPS = 1e-5
#: luc's normalisation epsilon, (s - mu) / (sigma + 1e-6) (`src/deep/nets.rs`).
LUC_NORM_EPS = 1e-6


class ExportError(Exception):
    """A problem with the input or the output, in one line; the CLI prints it and exits 2."""


def _shape(t: Any) -> str:
    return "[" + ", ".join(str(int(d)) for d in t.shape) + "]"


def _dims(dims: Sequence[int]) -> str:
    return "[" + ", ".join(str(int(d)) for d in dims) + "]"


# --------------------------------------------------------------------------------------------
# The converted policy, in the layout's orientation, and the writer shared by every converter.
# --------------------------------------------------------------------------------------------


@dataclass
class Policy:
    """An actor and a critic ensemble in ``luc-policy-critic/1``'s orientation (float32, CPU).

    ``pi_hidden``: (weight [out, in], bias [out]) per hidden layer; ``pi_mean``, ``pi_log_std``:
    the heads; ``q_layers``: (weight [K, out, in], bias [K, out]) per layer, the last the output.
    """

    env: str
    gamma: float
    pi_hidden: list[tuple[torch.Tensor, torch.Tensor]]
    pi_mean: tuple[torch.Tensor, torch.Tensor]
    pi_log_std: tuple[torch.Tensor, torch.Tensor]
    q_layers: list[tuple[torch.Tensor, torch.Tensor]]
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    max_action: float = 1.0
    layer_norm: bool = False
    obs_mean: torch.Tensor | None = None
    obs_std: torch.Tensor | None = None
    obs_norm_eps: float = 1e-6
    source: str | None = None

    def tensors(self) -> dict[str, torch.Tensor]:
        out: dict[str, torch.Tensor] = {}

        def put(name: str, t: torch.Tensor) -> None:
            # Own, contiguous storage: safetensors refuses shared or strided tensors.
            out[name] = t.detach().to(device="cpu", dtype=torch.float32).contiguous().clone()

        for i, (w, b) in enumerate(self.pi_hidden):
            put(f"pi.hidden.{i}.weight", w)
            put(f"pi.hidden.{i}.bias", b)
        put("pi.mean.weight", self.pi_mean[0])
        put("pi.mean.bias", self.pi_mean[1])
        put("pi.log_std.weight", self.pi_log_std[0])
        put("pi.log_std.bias", self.pi_log_std[1])
        for l, (w, b) in enumerate(self.q_layers):
            put(f"q.{l}.weight", w)
            put(f"q.{l}.bias", b)
        if self.obs_mean is not None:
            put("obs_mean", self.obs_mean)
            put("obs_std", self.obs_std)
        return out

    def header(self, probe: dict[str, Any]) -> dict[str, Any]:
        obs_dim, act_dim = ENVS[self.env]
        h: dict[str, Any] = {
            "format": FORMAT,
            "env": self.env,
            "obs_dim": obs_dim,
            "act_dim": act_dim,
            "action_low": -float(self.max_action),
            "action_high": float(self.max_action),
            "gamma": float(self.gamma),
            "actor": {
                "hidden": [int(w.shape[0]) for w, _ in self.pi_hidden],
                "activation": "relu",
                "head": "tanh_gaussian",
                "log_std_min": float(self.log_std_min),
                "log_std_max": float(self.log_std_max),
            },
            "critic": {
                "num_qs": int(self.q_layers[0][0].shape[0]),
                "hidden": [int(w.shape[1]) for w, _ in self.q_layers[:-1]],
                "activation": "relu",
                "layer_norm": bool(self.layer_norm),
            },
            "obs_norm": None if self.obs_mean is None else {"eps": float(self.obs_norm_eps)},
            "probe": probe,
        }
        if self.source is not None:
            h["source"] = self.source
        return h


#: A source model's forward pass: (obs [P, obs_dim], act [P, act_dim]) float32 ->
#: (mean [P, act_dim], log_std [P, act_dim] after the clamp, q [K, P]).
SourceForward = Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor]]


def probe_inputs(obs_dim: int, act_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The probe's fixed inputs: observations ~ N(0, 1), actions ~ U(-1, 1), float32."""
    g = torch.Generator().manual_seed(PROBE_SEED)
    obs = torch.randn(PROBE_SIZE, obs_dim, generator=g, dtype=torch.float32)
    act = torch.rand(PROBE_SIZE, act_dim, generator=g, dtype=torch.float32) * 2.0 - 1.0
    return obs, act


def compute_probe(env: str, forward: SourceForward, what: str) -> dict[str, Any]:
    obs_dim, act_dim = ENVS[env]
    obs, act = probe_inputs(obs_dim, act_dim)
    with torch.no_grad():
        mean, log_std, q = forward(obs, act)
    probe = {"obs": obs, "act": act, "mean": mean, "log_std": log_std, "q": q}
    out: dict[str, Any] = {}
    for name, t in probe.items():
        t = t.detach().to(device="cpu", dtype=torch.float32)
        if not bool(torch.isfinite(t).all()):
            raise ExportError(f"{what}: the model's `{name}` on the probe is not finite")
        out[name] = t.tolist()
    if np.shape(out["q"])[1] != PROBE_SIZE:  # pragma: no cover - a converter bug
        raise ExportError(f"{what}: q on the probe has shape {np.shape(out['q'])}")
    return out


def _check_finite(t: torch.Tensor, what: str, key: str) -> None:
    if not bool(torch.isfinite(t).all()):
        raise ExportError(f"{what}: `{key}` holds NaN or infinite values")


def write_policy(policy: Policy, forward: SourceForward, out: str | os.PathLike, what: str) -> dict[str, Any]:
    """Writes ``policy`` to ``out`` atomically, with the probe of the source model ``forward``,
    after the self-check of the written file; returns the header. ``what`` names the source."""
    if not (0.0 <= policy.gamma < 1.0) or not math.isfinite(policy.gamma):
        raise ExportError(f"{what}: gamma {policy.gamma} is not in [0, 1)")
    if not (math.isfinite(policy.max_action) and policy.max_action > 0):
        raise ExportError(f"{what}: max_action {policy.max_action} is not a positive number")
    if not (
        math.isfinite(policy.log_std_min)
        and math.isfinite(policy.log_std_max)
        and policy.log_std_min < policy.log_std_max
    ):
        raise ExportError(
            f"{what}: log_std_min {policy.log_std_min} and log_std_max {policy.log_std_max} "
            "are not finite with min < max"
        )
    if policy.q_layers[0][0].shape[0] < 2:
        raise ExportError(
            f"{what}: {policy.q_layers[0][0].shape[0]} critic(s); luc needs an ensemble of at least 2 "
            "(its uncertainty is the ensemble's spread)"
        )
    tensors = policy.tensors()
    for k, t in tensors.items():
        _check_finite(t, what, k)
    probe = compute_probe(policy.env, forward, what)
    header = policy.header(probe)
    text = json.dumps(header, allow_nan=False, separators=(",", ":"))

    out = Path(out)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ExportError(f"{out}: the folder {parent} does not exist")
    if out.is_dir():
        raise ExportError(f"{out}: is a folder; -o names the file to write")
    fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{out.name}.", suffix=".tmp")
    os.close(fd)
    try:
        try:
            save_file(tensors, tmp, metadata={"luc": text})
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
        except OSError as e:
            raise ExportError(f"{out}: cannot write ({e.strerror or e})") from None
        self_check(tmp, str(out))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, out)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return header


# --------------------------------------------------------------------------------------------
# The self-check: the layout's forward pass, from its specification, in NumPy float64.
# --------------------------------------------------------------------------------------------


def layout_forward(header: dict[str, Any], t: dict[str, np.ndarray], obs: np.ndarray, act: np.ndarray):
    """``luc-policy-critic/1``'s networks on (obs [P, D], act [P, A]): (mean, log_std, q [K, P])."""
    x = obs.astype(np.float64)
    if header["obs_norm"] is not None:
        x = (x - t["obs_mean"]) / (t["obs_std"] + float(header["obs_norm"]["eps"]))
    h = x
    for i in range(len(header["actor"]["hidden"])):
        h = np.maximum(h @ t[f"pi.hidden.{i}.weight"].T + t[f"pi.hidden.{i}.bias"], 0.0)
    mean = h @ t["pi.mean.weight"].T + t["pi.mean.bias"]
    log_std = np.clip(
        h @ t["pi.log_std.weight"].T + t["pi.log_std.bias"],
        header["actor"]["log_std_min"],
        header["actor"]["log_std_max"],
    )
    layers = len(header["critic"]["hidden"]) + 1
    z = np.concatenate([x, act.astype(np.float64)], axis=1)
    qs = []
    for k in range(header["critic"]["num_qs"]):
        h = z
        for l in range(layers):
            h = h @ t[f"q.{l}.weight"][k].T + t[f"q.{l}.bias"][k]
            if l + 1 < layers:
                if header["critic"]["layer_norm"]:
                    m = h.mean(axis=1, keepdims=True)
                    v = ((h - m) ** 2).mean(axis=1, keepdims=True)
                    h = (h - m) / np.sqrt(v + LAYER_NORM_EPS)
                h = np.maximum(h, 0.0)
        qs.append(h[:, 0])
    return mean, log_std, np.stack(qs)


def layout_shapes(header: dict[str, Any]) -> dict[str, tuple[int, ...]]:
    """Every tensor the layout requires of ``header``, with its shape."""
    d, a = header["obs_dim"], header["act_dim"]
    hs = [d] + list(header["actor"]["hidden"])
    s: dict[str, tuple[int, ...]] = {}
    for i in range(len(hs) - 1):
        s[f"pi.hidden.{i}.weight"] = (hs[i + 1], hs[i])
        s[f"pi.hidden.{i}.bias"] = (hs[i + 1],)
    for head in ("mean", "log_std"):
        s[f"pi.{head}.weight"] = (a, hs[-1])
        s[f"pi.{head}.bias"] = (a,)
    k = header["critic"]["num_qs"]
    qs = [d + a] + list(header["critic"]["hidden"]) + [1]
    for l in range(len(qs) - 1):
        s[f"q.{l}.weight"] = (k, qs[l + 1], qs[l])
        s[f"q.{l}.bias"] = (k, qs[l + 1])
    if header["obs_norm"] is not None:
        s["obs_mean"] = (d,)
        s["obs_std"] = (d,)
    return s


def self_check(path: str, name: str) -> float:
    """Reads the file at ``path`` back (``name`` in messages) and checks it against its probe;
    returns the largest relative deviation."""
    with safe_open(path, framework="numpy") as f:
        header = json.loads(f.metadata()["luc"])
        t = {k: f.get_tensor(k) for k in f.keys()}
    want = layout_shapes(header)
    for k in sorted(set(want) | set(t)):
        if k not in t:
            raise ExportError(f"self-check of {name}: tensor `{k}` is missing")
        if k not in want:
            raise ExportError(f"self-check of {name}: tensor `{k}` is not part of the layout")
        if t[k].dtype != np.float32 or tuple(t[k].shape) != want[k]:
            raise ExportError(
                f"self-check of {name}: tensor `{k}` is {t[k].dtype} {_dims(t[k].shape)}, "
                f"expected float32 {_dims(want[k])}"
            )
    t64 = {k: v.astype(np.float64) for k, v in t.items()}
    p = header["probe"]
    mean, log_std, q = layout_forward(header, t64, np.array(p["obs"]), np.array(p["act"]))
    worst = 0.0
    for label, got, exp in (("mean", mean, p["mean"]), ("log_std", log_std, p["log_std"]), ("q", q, p["q"])):
        exp = np.array(exp, dtype=np.float64)
        if got.shape != exp.shape:
            raise ExportError(
                f"self-check of {name}: `{label}` has shape {_dims(got.shape)} from the tensors, "
                f"{_dims(exp.shape)} in the probe"
            )
        dev = np.abs(got - exp) / (1.0 + np.abs(exp))
        i = np.unravel_index(int(np.argmax(dev)), dev.shape)
        worst = max(worst, float(dev[i]))
        if not np.isfinite(got).all() or dev[i] > SELF_CHECK_TOL:
            idx = "][".join(str(int(j)) for j in i)
            raise ExportError(
                f"self-check of {name}: probe {label}[{idx}] is {exp[i]:.9g} from the source model "
                f"but {got[i]:.9g} from the written tensors (tolerance {SELF_CHECK_TOL:g} * (1 + |value|)): "
                "the conversion is wrong"
            )
    return worst


# --------------------------------------------------------------------------------------------
# Loading helpers.
# --------------------------------------------------------------------------------------------


def _env_dims(env: str, what: str) -> tuple[int, int]:
    if env not in ENVS:
        raise ExportError(f"{what}: environment {env!r} is not one luc simulates (expected {', '.join(ENVS)})")
    return ENVS[env]


def _torch_load(path: str, weights_only: bool) -> Any:
    p = Path(path)
    if not p.exists():
        raise ExportError(f"{path}: no such file")
    if p.is_dir():
        raise ExportError(f"{path}: is a folder, not a checkpoint file")
    try:
        return torch.load(p, map_location="cpu", weights_only=weights_only)
    except Exception as e:  # torch raises many kinds; one line of it says enough
        text = re.sub(r"\x1b\[[0-9;]*m", "", str(e))
        unsupported = re.search(r"Unsupported global: GLOBAL ([\w.]+)", text)
        if weights_only and unsupported:
            raise ExportError(
                f"{path}: holds Python objects, not only tensors ({unsupported.group(1)}), which "
                "torch.load(weights_only=True) does not run; CORL's checkpoint is torch.save(trainer.state_dict()) "
                "(for whole nn.Modules, the `modules` subcommand)"
            ) from None
        first = (text.strip().splitlines() or [""])[0]
        raise ExportError(
            f"{path}: not a checkpoint torch.load can read ({type(e).__name__}{': ' + first if first else ''})"
        ) from None


def _float_tensor(v: Any, what: str, key: str) -> torch.Tensor:
    if isinstance(v, np.ndarray):
        v = torch.from_numpy(v)
    if not isinstance(v, torch.Tensor):
        try:
            v = torch.as_tensor(v)
        except Exception:
            raise ExportError(f"{what}: `{key}` is a {type(v).__name__}, expected a tensor") from None
    if not (v.is_floating_point() or v.dtype in (torch.int32, torch.int64)):
        raise ExportError(f"{what}: `{key}` has dtype {v.dtype}, expected a floating-point tensor")
    return v.detach().to(device="cpu", dtype=torch.float32)


def _number(v: Any, what: str, key: str) -> float:
    if isinstance(v, torch.Tensor) and v.numel() == 1:
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ExportError(f"{what}: `{key}` is a {type(v).__name__}, expected a number")
    x = float(v)
    if not math.isfinite(x):
        raise ExportError(f"{what}: `{key}` is {x}, expected a finite number")
    return x


def _obs_norm(
    obs_mean: Any, obs_std: Any, eps: float, obs_dim: int, what: str
) -> tuple[torch.Tensor | None, torch.Tensor | None]:
    if (obs_mean is None) != (obs_std is None):
        given = "obs_mean" if obs_std is None else "obs_std"
        raise ExportError(f"{what}: `{given}` is given without `{'obs_std' if given == 'obs_mean' else 'obs_mean'}`")
    if obs_mean is None:
        return None, None
    m = _float_tensor(obs_mean, what, "obs_mean")
    s = _float_tensor(obs_std, what, "obs_std")
    for key, t in (("obs_mean", m), ("obs_std", s)):
        if tuple(t.shape) != (obs_dim,):
            raise ExportError(f"{what}: `{key}` has shape {_shape(t)}, expected [{obs_dim}]")
        _check_finite(t, what, key)
    if not (math.isfinite(eps) and eps >= 0):
        raise ExportError(f"{what}: `obs_norm_eps` {eps} is not a non-negative number")
    if not bool((s + eps > 0).all()):
        j = int(torch.nonzero(s + eps <= 0)[0, 0])
        raise ExportError(f"{what}: `obs_std`[{j}] + obs_norm_eps is {float(s[j] + eps)}, expected > 0")
    return m, s


# --------------------------------------------------------------------------------------------
# corl: CORL's SAC-N / EDAC checkpoints.
# --------------------------------------------------------------------------------------------


def _indexed_layers(sd: dict[str, Any], prefix: str, what: str, group: str, allowed: set[str]) -> list[int]:
    """The indices i of ``{prefix}.{i}.weight`` / ``.bias`` in ``sd``, checked to be 0, 2, 4, …
    (Linear layers with a ReLU between); any key that is neither these nor in ``allowed`` is an
    error."""
    pat = re.compile(rf"^{re.escape(prefix)}\.(\d+)\.(weight|bias)$")
    idx: dict[int, set[str]] = {}
    for k in sd:
        m = pat.match(k)
        if m:
            idx.setdefault(int(m.group(1)), set()).add(m.group(2))
        elif k not in allowed:
            raise ExportError(
                f"{what}: {group} key `{k}` is not part of CORL's layout (expected {prefix}.N.weight/bias"
                + (", " + ", ".join(sorted(allowed)) if allowed else "")
                + ")"
            )
    if not idx:
        raise ExportError(f"{what}: {group} key `{prefix}.0.weight` is missing")
    order = sorted(idx)
    for n, i in enumerate(order):
        if i != 2 * n:
            raise ExportError(
                f"{what}: {group} key `{prefix}.{i}.weight` found where `{prefix}.{2 * n}.weight` "
                "was expected (Linear layers at 0, 2, 4, …, a ReLU between)"
            )
        for part in ("weight", "bias"):
            if part not in idx[i]:
                raise ExportError(f"{what}: {group} key `{prefix}.{i}.{part}` is missing")
    return order


def _get(sd: dict[str, Any], key: str, what: str, group: str) -> torch.Tensor:
    if key not in sd:
        raise ExportError(f"{what}: {group} key `{key}` is missing")
    v = sd[key]
    if not isinstance(v, torch.Tensor) or not v.is_floating_point():
        desc = f"dtype {v.dtype}" if isinstance(v, torch.Tensor) else f"a {type(v).__name__}"
        raise ExportError(f"{what}: {group} key `{key}` is {desc}, expected a float tensor")
    t = v.detach().to(device="cpu", dtype=torch.float32)
    if not bool(torch.isfinite(t).all()):
        raise ExportError(f"{what}: {group} key `{key}` holds NaN or infinite values")
    return t


def _expect(t: torch.Tensor, dims: Sequence[int], what: str, group: str, key: str, why: str = "") -> None:
    if tuple(t.shape) != tuple(dims):
        raise ExportError(
            f"{what}: {group} key `{key}` has shape {_shape(t)}, expected {_dims(dims)}" + (f" ({why})" if why else "")
        )


def export_corl(
    ckpt: str | os.PathLike, *, env: str, gamma: float, out: str | os.PathLike, max_action: float = 1.0
) -> dict[str, Any]:
    """Converts a CORL SAC-N/EDAC checkpoint (``torch.save(trainer.state_dict())``) to ``out``;
    returns the header written."""
    what = str(ckpt)
    obs_dim, act_dim = _env_dims(env, what)
    sd = _torch_load(what, weights_only=True)
    if not isinstance(sd, dict):
        raise ExportError(f"{what}: holds a {type(sd).__name__}, expected CORL's trainer.state_dict() (a dict)")
    for key in ("actor", "critic"):
        if key not in sd:
            raise ExportError(
                f"{what}: key `{key}` is missing (expected CORL's trainer.state_dict() with `actor` and `critic`; "
                f"found {', '.join(map(str, sd)) or 'no keys'})"
            )
        if not isinstance(sd[key], dict):
            raise ExportError(f"{what}: `{key}` is a {type(sd[key]).__name__}, expected a state_dict")
    actor, critic = sd["actor"], sd["critic"]

    # The actor: trunk.{0,2,4}.{weight,bias} ([out, in], ReLU after each), mu.*, log_sigma.*.
    heads = {"mu.weight", "mu.bias", "log_sigma.weight", "log_sigma.bias"}
    hidden = []
    width = obs_dim
    for n, i in enumerate(_indexed_layers(actor, "trunk", what, "actor", heads)):
        w = _get(actor, f"trunk.{i}.weight", what, "actor")
        if w.dim() != 2:
            raise ExportError(f"{what}: actor key `trunk.{i}.weight` has shape {_shape(w)}, expected [out, {width}]")
        why = f"{env} observations have {obs_dim} dimensions" if n == 0 else f"the previous layer has {width} outputs"
        _expect(w, (w.shape[0], width), what, "actor", f"trunk.{i}.weight", why)
        b = _get(actor, f"trunk.{i}.bias", what, "actor")
        _expect(b, (w.shape[0],), what, "actor", f"trunk.{i}.bias")
        hidden.append((w, b))
        width = int(w.shape[0])
    heads_t = {}
    for head in ("mu", "log_sigma"):
        w = _get(actor, f"{head}.weight", what, "actor")
        _expect(w, (act_dim, width), what, "actor", f"{head}.weight", f"{env} actions have {act_dim} dimensions, the trunk {width} outputs")
        b = _get(actor, f"{head}.bias", what, "actor")
        _expect(b, (act_dim,), what, "actor", f"{head}.bias")
        heads_t[head] = (w, b)

    # The critic: critic.{0,2,4,6}.weight [N, in, out], .bias [N, 1, out], ReLU between.
    order = _indexed_layers(critic, "critic", what, "critic", set())
    if len(order) < 2:
        raise ExportError(f"{what}: critic key `critic.2.weight` is missing (CORL's critic has hidden layers)")
    w0 = _get(critic, "critic.0.weight", what, "critic")
    if w0.dim() != 3:
        raise ExportError(
            f"{what}: critic key `critic.0.weight` has shape {_shape(w0)}, expected [N, {obs_dim + act_dim}, out] "
            "(CORL's VectorizedCritic)"
        )
    k = int(w0.shape[0])
    if k < 2:
        raise ExportError(
            f"{what}: critic key `critic.0.weight` has shape {_shape(w0)}: {k} critic; luc needs an ensemble "
            "of at least 2 (its uncertainty is the ensemble's spread)"
        )
    q_src = []
    width = obs_dim + act_dim
    for n, i in enumerate(order):
        last = n == len(order) - 1
        key = f"critic.{i}.weight"
        w = _get(critic, key, what, "critic")
        if n == 0:
            why = f"N critics, input obs {obs_dim} + act {act_dim}"
        elif last:
            why = f"the output layer of the {k} critics: {width} inputs, 1 output"
        else:
            why = f"{k} critics, the previous layer has {width} outputs"
        if w.dim() != 3 or (last and w.shape[2] != 1):
            out_dim = "1" if last else "out"
            raise ExportError(
                f"{what}: critic key `{key}` has shape {_shape(w)}, expected [{k}, {width}, {out_dim}] ({why})"
            )
        out_dim = int(w.shape[2])
        _expect(w, (k, width, out_dim), what, "critic", key, why)
        b = _get(critic, f"critic.{i}.bias", what, "critic")
        _expect(b, (k, 1, out_dim), what, "critic", f"critic.{i}.bias")
        q_src.append((w, b))
        width = out_dim

    policy = Policy(
        env=env,
        gamma=float(gamma),
        pi_hidden=hidden,
        pi_mean=heads_t["mu"],
        pi_log_std=heads_t["log_sigma"],
        q_layers=[(w.transpose(1, 2), b.squeeze(1)) for w, b in q_src],
        log_std_min=-5.0,
        log_std_max=2.0,
        max_action=float(max_action),
        source=f"CORL checkpoint {ckpt} (SAC-N/EDAC layout), converted by {TOOL}",
    )

    def forward(obs: torch.Tensor, act: torch.Tensor):
        # CORL's Actor.forward and VectorizedCritic.forward, on the tensors as loaded.
        h = obs
        for w, b in hidden:
            h = torch.relu(F.linear(h, w, b))
        mu = F.linear(h, *heads_t["mu"])
        log_sigma = torch.clip(F.linear(h, *heads_t["log_sigma"]), -5, 2)
        x = torch.cat([obs, act], dim=-1).unsqueeze(0).repeat_interleave(k, dim=0)
        for n, (w, b) in enumerate(q_src):
            x = x @ w + b
            if n + 1 < len(q_src):
                x = torch.relu(x)
        return mu, log_sigma, x.squeeze(-1)

    return write_policy(policy, forward, out, what)


# --------------------------------------------------------------------------------------------
# modules: plain PyTorch nn.Sequential / nn.Linear.
# --------------------------------------------------------------------------------------------

MODULE_KEYS = ("actor_trunk", "mean", "log_std", "critics")
MODULE_OPTIONAL = ("obs_mean", "obs_std", "obs_norm_eps", "log_std_min", "log_std_max", "max_action")


def _linear(m: Any, what: str, name: str) -> tuple[torch.Tensor, torch.Tensor]:
    if not isinstance(m, nn.Linear):
        raise ExportError(f"{what}: `{name}` is a {type(m).__name__}, expected nn.Linear")
    w = m.weight.detach().to(device="cpu", dtype=torch.float32)
    b = (
        m.bias.detach().to(device="cpu", dtype=torch.float32)
        if m.bias is not None
        else torch.zeros(w.shape[0], dtype=torch.float32)
    )
    _check_finite(w, what, f"{name}.weight")
    _check_finite(b, what, f"{name}.bias")
    return w, b


def _mlp(seq: Any, what: str, name: str, ends_with_relu: bool) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The Linear layers of an nn.Sequential Linear, ReLU, Linear, … (ending with a ReLU or a
    Linear as asked); anything else is an error naming the module."""
    if not isinstance(seq, nn.Sequential):
        raise ExportError(f"{what}: `{name}` is a {type(seq).__name__}, expected nn.Sequential")
    mods = list(seq)
    if not mods:
        raise ExportError(f"{what}: `{name}` is an empty nn.Sequential")
    layers = []
    for j, m in enumerate(mods):
        want_linear = j % 2 == 0
        if want_linear and not isinstance(m, nn.Linear):
            raise ExportError(
                f"{what}: `{name}[{j}]` is a {type(m).__name__}, expected nn.Linear "
                "(only nn.Linear and nn.ReLU, alternating, are supported)"
            )
        if not want_linear and not isinstance(m, nn.ReLU):
            raise ExportError(
                f"{what}: `{name}[{j}]` is a {type(m).__name__}, expected nn.ReLU "
                "(only nn.Linear and nn.ReLU, alternating, are supported)"
            )
        if want_linear:
            layers.append(_linear(m, what, f"{name}[{j}]"))
    last_relu = len(mods) % 2 == 0
    if ends_with_relu and not last_relu:
        raise ExportError(f"{what}: `{name}` ends with nn.Linear, expected nn.ReLU (the trunk's features feed the heads)")
    if not ends_with_relu and last_relu:
        raise ExportError(f"{what}: `{name}` ends with nn.ReLU, expected nn.Linear (the Q-value output)")
    return layers


def _chain(layers: list[tuple[torch.Tensor, torch.Tensor]], inp: int, what: str, name: str, why0: str) -> None:
    width = inp
    j = 0
    for w, _ in layers:
        if int(w.shape[1]) != width:
            why = why0 if j == 0 else f"the previous Linear has {width} outputs"
            raise ExportError(
                f"{what}: `{name}[{j}]` has in_features {int(w.shape[1])}, expected {width} ({why})"
            )
        width = int(w.shape[0])
        j += 2


def export_modules(
    actor_trunk: nn.Sequential,
    mean: nn.Linear,
    log_std: nn.Linear,
    critics: Sequence[nn.Sequential],
    *,
    env: str,
    gamma: float,
    out: str | os.PathLike,
    obs_mean: Any = None,
    obs_std: Any = None,
    obs_norm_eps: float = 1e-6,
    log_std_min: float = -5.0,
    log_std_max: float = 2.0,
    max_action: float = 1.0,
    source: str | None = None,
) -> dict[str, Any]:
    """Writes a ``luc-policy-critic/1`` file from PyTorch modules; returns the header written.

    The model is: ``x = (obs - obs_mean) / (obs_std + obs_norm_eps)`` (or ``obs`` without
    ``obs_mean``/``obs_std``); ``h = actor_trunk(x)``; ``mean(h)``,
    ``log_std(h).clamp(log_std_min, log_std_max)``, action ``tanh(z) * max_action`` with
    ``z ~ N(mean, exp(log_std))``; ``Q_k = critics[k](torch.cat([x, act], -1))``. The modules
    hold only nn.Linear and nn.ReLU (see the module docstring); they are not modified. Raises
    :class:`ExportError` on anything that does not fit.
    """
    return _export_modules(
        actor_trunk,
        mean,
        log_std,
        critics,
        env=env,
        gamma=gamma,
        out=out,
        obs_mean=obs_mean,
        obs_std=obs_std,
        obs_norm_eps=obs_norm_eps,
        log_std_min=log_std_min,
        log_std_max=log_std_max,
        max_action=max_action,
        source=source,
        what="export_modules",
    )


def _export_modules(
    actor_trunk: Any,
    mean: Any,
    log_std: Any,
    critics: Any,
    *,
    env: str,
    gamma: Any,
    out: str | os.PathLike,
    obs_mean: Any,
    obs_std: Any,
    obs_norm_eps: Any,
    log_std_min: Any,
    log_std_max: Any,
    max_action: Any,
    source: str | None,
    what: str,
) -> dict[str, Any]:
    obs_dim, act_dim = _env_dims(env, what)
    gamma = _number(gamma, what, "gamma")
    obs_norm_eps = _number(obs_norm_eps, what, "obs_norm_eps")
    log_std_min = _number(log_std_min, what, "log_std_min")
    log_std_max = _number(log_std_max, what, "log_std_max")
    max_action = _number(max_action, what, "max_action")

    trunk = _mlp(actor_trunk, what, "actor_trunk", ends_with_relu=True)
    _chain(trunk, obs_dim, what, "actor_trunk", f"{env} observations have {obs_dim} dimensions")
    width = int(trunk[-1][0].shape[0])
    heads = {}
    for name, m in (("mean", mean), ("log_std", log_std)):
        w, b = _linear(m, what, name)
        if tuple(w.shape) != (act_dim, width):
            raise ExportError(
                f"{what}: `{name}` is Linear({int(w.shape[1])}, {int(w.shape[0])}), expected Linear({width}, {act_dim}) "
                f"(the trunk has {width} outputs, {env} actions {act_dim} dimensions)"
            )
        heads[name] = (w, b)

    if isinstance(critics, nn.Module) and not isinstance(critics, (nn.ModuleList, nn.Sequential)):
        raise ExportError(f"{what}: `critics` is a {type(critics).__name__}, expected a list of nn.Sequential")
    if isinstance(critics, nn.Sequential) or not isinstance(critics, (list, tuple, nn.ModuleList)):
        raise ExportError(f"{what}: `critics` is a {type(critics).__name__}, expected a list of nn.Sequential")
    critics = list(critics)
    members = []
    for j, c in enumerate(critics):
        layers = _mlp(c, what, f"critics[{j}]", ends_with_relu=False)
        _chain(layers, obs_dim + act_dim, what, f"critics[{j}]", f"concat(obs, act) has {obs_dim} + {act_dim} dimensions")
        if int(layers[-1][0].shape[0]) != 1:
            raise ExportError(
                f"{what}: `critics[{j}][{2 * (len(layers) - 1)}]` has out_features {int(layers[-1][0].shape[0])}, expected 1 (Q)"
            )
        if members:
            s0 = [tuple(w.shape) for w, _ in members[0]]
            sj = [tuple(w.shape) for w, _ in layers]
            if s0 != sj:
                raise ExportError(
                    f"{what}: `critics[{j}]` has widths {[s[0] for s in sj[:-1]]}, `critics[0]` {[s[0] for s in s0[:-1]]}: "
                    "every critic must have the same hidden sizes"
                )
        members.append(layers)
    if len(members) < 2:
        raise ExportError(f"{what}: `critics` has {len(members)} module(s); luc needs an ensemble of at least 2")
    m, s = _obs_norm(obs_mean, obs_std, obs_norm_eps, obs_dim, what)

    q_layers = []
    for l in range(len(members[0])):
        q_layers.append(
            (torch.stack([mem[l][0] for mem in members]), torch.stack([mem[l][1] for mem in members]))
        )
    policy = Policy(
        env=env,
        gamma=gamma,
        pi_hidden=trunk,
        pi_mean=heads["mean"],
        pi_log_std=heads["log_std"],
        q_layers=q_layers,
        log_std_min=log_std_min,
        log_std_max=log_std_max,
        max_action=max_action,
        obs_mean=m,
        obs_std=s,
        obs_norm_eps=obs_norm_eps,
        source=source if source is not None else f"PyTorch modules (export_modules), converted by {TOOL}",
    )

    # The source model itself: float32 CPU copies of the modules (the caller's are untouched).
    def cpu32(mod: nn.Module) -> nn.Module:
        return copy.deepcopy(mod).to(device="cpu", dtype=torch.float32).eval()

    trunk_m, mean_m, log_std_m = cpu32(actor_trunk), cpu32(mean), cpu32(log_std)
    critic_m = [cpu32(c) for c in critics]

    def forward(obs: torch.Tensor, act: torch.Tensor):
        x = obs if m is None else (obs - m) / (s + obs_norm_eps)
        h = trunk_m(x)
        mu = mean_m(h)
        ls = log_std_m(h).clamp(log_std_min, log_std_max)
        xa = torch.cat([x, act], dim=-1)
        q = torch.stack([c(xa).squeeze(-1) for c in critic_m])
        return mu, ls, q

    return write_policy(policy, forward, out, what)


def export_modules_file(path: str | os.PathLike, *, env: str, gamma: float, out: str | os.PathLike) -> dict[str, Any]:
    """The ``modules`` subcommand: reads FILE.pt (``torch.load(weights_only=False)``: trusted
    files only) and calls :func:`export_modules`."""
    what = str(path)
    d = _torch_load(what, weights_only=False)
    if not isinstance(d, dict):
        raise ExportError(f"{what}: holds a {type(d).__name__}, expected a dict with keys {', '.join(MODULE_KEYS)}")
    for k in MODULE_KEYS:
        if k not in d:
            raise ExportError(f"{what}: key `{k}` is missing (expected {', '.join(MODULE_KEYS)}; optional {', '.join(MODULE_OPTIONAL)})")
    for k in d:
        if k not in MODULE_KEYS and k not in MODULE_OPTIONAL:
            raise ExportError(
                f"{what}: key `{k}` is not known (expected {', '.join(MODULE_KEYS)}; optional {', '.join(MODULE_OPTIONAL)})"
            )
    opt = {
        "obs_mean": None,
        "obs_std": None,
        "obs_norm_eps": 1e-6,
        "log_std_min": -5.0,
        "log_std_max": 2.0,
        "max_action": 1.0,
    }
    opt.update({k: d[k] for k in MODULE_OPTIONAL if k in d and d[k] is not None})
    return _export_modules(
        d["actor_trunk"],
        d["mean"],
        d["log_std"],
        d["critics"],
        env=env,
        gamma=gamma,
        out=out,
        source=f"PyTorch modules {path} (nn.Sequential/nn.Linear), converted by {TOOL}",
        what=what,
        **opt,
    )


# --------------------------------------------------------------------------------------------
# luc-agent: luc's own luc-agent/1 checkpoints (src/deep/agent.rs, nets.rs, checkpoint.rs).
# --------------------------------------------------------------------------------------------


def export_luc_agent(ckpt: str | os.PathLike, *, out: str | os.PathLike) -> dict[str, Any]:
    """Converts a ``luc-agent/1`` checkpoint (``luc train``'s ``checkpoint.safetensors``) to
    ``out``; returns the header written."""
    what = str(ckpt)
    p = Path(what)
    if not p.exists():
        raise ExportError(f"{what}: no such file")
    try:
        with safe_open(what, framework="pt") as f:
            meta = f.metadata() or {}
            names = list(f.keys())
            # Only the networks are read: q_target.*, log_alpha and opt.* are dropped.
            raw = {k: f.get_tensor(k) for k in names if k.startswith(("pi.", "q."))}
    except ExportError:
        raise
    except Exception as e:
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise ExportError(f"{what}: not a safetensors file ({first})") from None
    if "luc" not in meta:
        raise ExportError(f"{what}: no `luc` header entry: not a luc file")
    try:
        h = json.loads(meta["luc"])
    except json.JSONDecodeError as e:
        raise ExportError(f"{what}: header entry `luc` is not JSON ({e})") from None
    if not isinstance(h, dict):
        raise ExportError(f"{what}: header entry `luc` is not a JSON object")
    fmt = h.get("format")
    if fmt != AGENT_FORMAT:
        hint = " (already converted)" if fmt == FORMAT else ""
        raise ExportError(f"{what}: header.luc.format is {json.dumps(fmt)}, expected \"{AGENT_FORMAT}\"{hint}")
    for name in names:
        if not (name.startswith(("pi.", "q.", "q_target.", "opt.")) or name == "log_alpha"):
            raise ExportError(f"{what}: tensor `{name}` is not part of a {AGENT_FORMAT} checkpoint")
    cfg = h.get("config")
    if not isinstance(cfg, dict):
        raise ExportError(f"{what}: header.luc.config is missing")

    def field_(obj: dict, key: str, path: str, kind: type | tuple, default: Any = None, required: bool = True):
        if key not in obj:
            if required:
                raise ExportError(f"{what}: header.luc.{path}{key} is missing")
            return default
        v = obj[key]
        if isinstance(v, bool) and kind is not bool:
            raise ExportError(f"{what}: header.luc.{path}{key} is {json.dumps(v)}, expected a number")
        if not isinstance(v, kind):
            raise ExportError(f"{what}: header.luc.{path}{key} is {json.dumps(v)}, of the wrong type")
        return v

    env_name = field_(cfg, "env", "config.", str)
    if env_name not in LUC_ENVS:
        raise ExportError(f"{what}: header.luc.config.env is {json.dumps(env_name)}, expected one of {', '.join(LUC_ENVS)}")
    env = LUC_ENVS[env_name]
    obs_dim, act_dim = ENVS[env]
    for key, want in (("obs_dim", obs_dim), ("act_dim", act_dim)):
        v = field_(h, key, "", int)
        if v != want:
            raise ExportError(f"{what}: header.luc.{key} is {v}, but {env} has {want}")
    gamma = float(field_(cfg, "gamma", "config.", (int, float)))
    k = field_(cfg, "num_qs", "config.", int)
    width = field_(cfg, "width", "config.", int)
    hidden = field_(cfg, "hidden", "config.", int)
    layer_norm = field_(cfg, "critic_layer_norm", "config.", bool, default=False, required=False)
    if k < 1 or width < 1 or hidden < 1:
        raise ExportError(f"{what}: header.luc.config has num_qs {k}, width {width}, hidden {hidden}")

    # The tensors luc's VarStore names (tch joins paths with "."): src/deep/nets.rs.
    want: dict[str, tuple[int, ...]] = {}
    inp = obs_dim
    for i in range(hidden):
        want[f"pi.h{i}.w"] = (inp, width)
        want[f"pi.h{i}.b"] = (width,)
        inp = width
    for head in ("mean", "log_std"):
        want[f"pi.{head}.w"] = (width, act_dim)
        want[f"pi.{head}.b"] = (act_dim,)
    inp = obs_dim + act_dim
    for i in range(hidden):
        want[f"q.h{i}.w"] = (k, inp, width)
        want[f"q.h{i}.b"] = (k, 1, width)
        inp = width
    want["q.out.w"] = (k, width, 1)
    want["q.out.b"] = (k, 1, 1)
    for net in ("pi", "q"):
        want[f"{net}.norm.obs_mean"] = (obs_dim,)
        want[f"{net}.norm.obs_std"] = (obs_dim,)
    t: dict[str, torch.Tensor] = {}
    for name, dims in want.items():
        if name not in raw:
            raise ExportError(f"{what}: tensor `{name}` is missing (a luc-agent/1 checkpoint with {hidden} hidden layers of {width})")
        v = raw[name]
        if v.dtype != torch.float32:
            raise ExportError(f"{what}: tensor `{name}` has dtype {v.dtype}, expected float32")
        if tuple(v.shape) != dims:
            raise ExportError(f"{what}: tensor `{name}` has shape {_shape(v)}, expected {_dims(dims)} (config: width {width}, hidden {hidden}, num_qs {k})")
        _check_finite(v, what, name)
        t[name] = v
    for name in raw:
        if name not in want:
            raise ExportError(f"{what}: tensor `{name}` is not part of a luc-agent/1 checkpoint with this configuration")
    for part in ("obs_mean", "obs_std"):
        if not torch.equal(t[f"pi.norm.{part}"], t[f"q.norm.{part}"]):
            j = int(torch.nonzero(t[f"pi.norm.{part}"] != t[f"q.norm.{part}"])[0, 0])
            raise ExportError(
                f"{what}: tensors `pi.norm.{part}` and `q.norm.{part}` differ (at [{j}]: "
                f"{float(t[f'pi.norm.{part}'][j]):.9g} and {float(t[f'q.norm.{part}'][j]):.9g}); "
                f"{FORMAT} has one observation normalisation for both networks"
            )

    pi_h = [(t[f"pi.h{i}.w"], t[f"pi.h{i}.b"]) for i in range(hidden)]
    q_src = [(t[f"q.h{i}.w"], t[f"q.h{i}.b"]) for i in range(hidden)] + [(t["q.out.w"], t["q.out.b"])]
    nm, ns = t["pi.norm.obs_mean"], t["pi.norm.obs_std"]
    desc = [str(cfg.get("algo", "?"))]
    if isinstance(cfg.get("task"), str):
        desc.append(f"{env_name}-{cfg['task']}")
    if isinstance(h.get("step"), int):
        desc.append(f"step {h['step']}")
    policy = Policy(
        env=env,
        gamma=gamma,
        pi_hidden=[(w.T, b) for w, b in pi_h],
        pi_mean=(t["pi.mean.w"].T, t["pi.mean.b"]),
        pi_log_std=(t["pi.log_std.w"].T, t["pi.log_std.b"]),
        q_layers=[(w.transpose(1, 2), b.squeeze(1)) for w, b in q_src],
        log_std_min=-5.0,
        log_std_max=2.0,
        max_action=1.0,
        layer_norm=layer_norm,
        obs_mean=nm,
        obs_std=ns,
        obs_norm_eps=LUC_NORM_EPS,
        source=f"{AGENT_FORMAT} checkpoint {ckpt} ({', '.join(desc)}), converted by {TOOL}",
    )

    def forward(obs: torch.Tensor, act: torch.Tensor):
        # luc's TanhGaussianPolicy::trunk and EnsembleCritic::forward (src/deep/nets.rs).
        x = (obs - nm) / (ns + LUC_NORM_EPS)
        hh = x
        for w, b in pi_h:
            hh = (hh.matmul(w) + b).relu()
        mu = hh.matmul(t["pi.mean.w"]) + t["pi.mean.b"]
        ls = (hh.matmul(t["pi.log_std.w"]) + t["pi.log_std.b"]).clamp(-5.0, 2.0)
        xa = torch.cat([x, act], 1)
        q = xa.unsqueeze(0).expand(k, xa.shape[0], xa.shape[1])
        for n, (w, b) in enumerate(q_src):
            q = torch.baddbmm(b, q, w)
            if n + 1 < len(q_src):
                if layer_norm:
                    q = F.layer_norm(q, [q.shape[2]], eps=LAYER_NORM_EPS)
                q = q.relu()
        return mu, ls, q.squeeze(-1)

    return write_policy(policy, forward, out, what)


# --------------------------------------------------------------------------------------------
# The command line.
# --------------------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """argparse, with its usage errors in one line and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's name
        self.exit(2, f"error: {self.prog}: {message} (see --help)\n")


def _gamma(s: str) -> float:
    try:
        g = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not a number") from None
    if not (0.0 <= g < 1.0):
        raise argparse.ArgumentTypeError(f"{s} is not in [0, 1)")
    return g


def _positive(s: str) -> float:
    try:
        x = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{s} is not a positive number")
    return x


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="export_policy.py",
        description=f"Convert a trained policy to {FORMAT} (docs/formats.md) for `luc certify`.",
        epilog="Exit status 0 on success, 2 on any error (one line on standard error).",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="{corl,modules,luc-agent}", parser_class=_Parser)
    envs = list(ENVS)

    c = sub.add_parser(
        "corl",
        help="a CORL SAC-N/EDAC checkpoint (torch.save(trainer.state_dict()))",
        description="Convert a CORL SAC-N/EDAC checkpoint: the dict of torch.save(trainer.state_dict()) "
        "(keys actor, critic, ...; target_critic, log_alpha and the optimisers are ignored). The depth, the "
        "widths and the number of critics are read from the tensors. Read with torch.load(weights_only=True).",
    )
    c.add_argument("ckpt", metavar="CKPT.pt")
    c.add_argument("--env", required=True, choices=envs, help="the Gymnasium id (D4RL's -v2 datasets have the same dynamics)")
    c.add_argument("--gamma", required=True, type=_gamma, help="the discount the critics were trained with (CORL's config.yaml `gamma`)")
    c.add_argument(
        "--max-action",
        type=_positive,
        default=1.0,
        help="CORL's config.yaml `max_action` (default 1; luc certifies only actors bounded by the environment's ±1)",
    )
    c.add_argument("-o", "--output", required=True, metavar="OUT.safetensors")

    m = sub.add_parser(
        "modules",
        help="whole PyTorch modules (nn.Sequential/nn.Linear); trusted files only",
        description="Convert torch.save({'actor_trunk': nn.Sequential, 'mean': nn.Linear, 'log_std': nn.Linear, "
        "'critics': [nn.Sequential, ...]}) of whole modules, with the optional keys obs_mean, obs_std, "
        "obs_norm_eps, log_std_min, log_std_max, max_action. The Sequentials hold only nn.Linear and nn.ReLU, "
        "alternating (the trunk ends with ReLU, each critic with Linear(h, 1) on cat([obs, act], -1)). "
        "WARNING: FILE.pt is read with torch.load(weights_only=False), which runs any code the pickle holds: "
        "only load files you trust.",
    )
    m.add_argument("file", metavar="FILE.pt")
    m.add_argument("--env", required=True, choices=envs, help="the Gymnasium id")
    m.add_argument("--gamma", required=True, type=_gamma, help="the discount the critics were trained with")
    m.add_argument("-o", "--output", required=True, metavar="OUT.safetensors")

    a = sub.add_parser(
        "luc-agent",
        help=f"luc's own {AGENT_FORMAT} checkpoint (luc train)",
        description=f"Convert a {AGENT_FORMAT} checkpoint (luc train's checkpoint.safetensors): the online critic "
        "ensemble q.*, the actor pi.* and the observation normalisation; the environment, gamma, the widths and "
        "the critics' LayerNorm come from its header. Target critics, log_alpha and Adam moments are dropped.",
    )
    a.add_argument("ckpt", metavar="CKPT.safetensors")
    a.add_argument("-o", "--output", required=True, metavar="OUT.safetensors")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "corl":
            if args.max_action != 1.0:
                sys.stderr.write(
                    f"warning: --max-action {args.max_action:g}: the file records action bounds ±{args.max_action:g}, "
                    "which luc certify refuses (it needs the environment's ±1)\n"
                )
            header = export_corl(args.ckpt, env=args.env, gamma=args.gamma, out=args.output, max_action=args.max_action)
        elif args.command == "modules":
            header = export_modules_file(args.file, env=args.env, gamma=args.gamma, out=args.output)
        else:
            header = export_luc_agent(args.ckpt, out=args.output)
    except ExportError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 2
    a, c = header["actor"], header["critic"]
    arrow = "→"
    print(
        f"wrote {args.output}: {header['env']}, actor {arrow.join(map(str, [header['obs_dim'], *a['hidden'], header['act_dim']]))}, "
        f"{c['num_qs']} critics {arrow.join(map(str, [header['obs_dim'] + header['act_dim'], *c['hidden'], 1]))}"
        f"{' (LayerNorm)' if c['layer_norm'] else ''}, obs_norm {'on' if header['obs_norm'] else 'off'}, "
        f"gamma {header['gamma']:g}; the probe agrees with the source model"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
