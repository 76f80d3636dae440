"""Time one training step (discriminator + generator update) of each network and profile.

    .venv/bin/python bench/train_step.py [--profiles smoke,cpu,paper] [--kinds lfg,hfg,voxel]
                                         [--steps 2] [--budget 3] [--paper-batch 2] [--threads 2]
                                         [--precisions float32,bfloat16]
                                         [--[no-]layers] [--json PATH] [--quick]

For every (profile, model) it reports

- the FLOPs of a step, counted from the layer shapes by forward hooks (convolution
  ``2 cin cout k^3 / groups`` per output voxel, transposed convolution the same per *input*
  voxel, linear ``2 in out``), a backward taken as twice its forward: with D trained, G
  forward + backward and D forward + backward on the real batch, the generated batch and
  again for the generator's loss (``3 F_G + 9 F_D``); with D skipped, G forward + backward,
  D forward on the real batch and forward + backward on the generated one (``3 F_G + 4 F_D``).
  Both loops are credited the same count (ours does less: no D weight gradients in the
  generator's backward);
- the best step time of :meth:`paper_repro.training.Trainer.train_step` ("ours") and of a
  plain reference loop with the same networks and batch (``--steps`` at least, more for
  cheap steps, the two loops alternating), with the discriminator trained ("D on") and
  skipped ("D skip") on every timed step; the ratio also by process CPU time, which load
  from other processes on a shared machine inflates less than wall time;
- achieved GFLOP/s, also as a fraction of a large float32 matmul timed at the start of the
  run (the CPU's practical peak); it is timed again at the end, which shows whether the
  machine's load changed meanwhile.

The reference is the structure of the DCGAN tutorial and of popular PyTorch 3D-GAN
reimplementations: ``zero_grad`` / ``backward`` for D on the real and then the detached fake
batch, ``step``; the skip rule as an ``if`` around D's backward and step (D's graph is built
either way); the generator's loss through D with D's weights requiring gradients.

Ours differs in three ways, all without changing the arithmetic of what is updated: D's
weights are frozen while the generator's loss is back-propagated (only the input gradient
is computed), a skipped step scores real data without a graph and reuses the one scoring
of the fake batch for the generator's loss, and D's two losses share one backward.

The ``paper`` profile runs at ``--paper-batch`` samples per step and D on only. A last table
times each layer of the paper LFG's forward passes (generator and discriminator), with the
generator's last up-convolution (64 -> 1 channel at 64^3) as the models compute it and as a
plain ``nn.ConvTranspose3d``.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import itertools
import time
from pathlib import Path
from typing import Iterator

import torch
import torch.nn.functional as F
from torch import nn

from paper_repro.config import Profile, load_profile
from paper_repro.models import build_models
from paper_repro.training import KIND_SPECS, TrainData, Trainer
from paper_repro.training.gan import SkipRule

from _common import machine, parse_with_quick, write_json  # bench/_common.py

_FLOP_LAYERS = (nn.Conv3d, nn.ConvTranspose3d, nn.Linear)


# --------------------------------------------------------------------------- FLOP counting
def layer_flops(module: nn.Module, inp: torch.Tensor, out: torch.Tensor) -> int:
    """Multiply-add FLOPs (2 per MAC) of one call of a conv, transposed conv or linear layer."""
    if isinstance(module, nn.Linear):
        return 2 * module.in_features * module.out_features * (inp.numel() // module.in_features)
    k = 1
    for s in module.kernel_size:
        k *= s
    per_voxel = 2 * module.in_channels * module.out_channels * k // module.groups
    if isinstance(module, nn.ConvTranspose3d):  # every input voxel scatters a full kernel
        return per_voxel * inp.shape[0] * inp[0, 0].numel()
    return per_voxel * out.shape[0] * out[0, 0].numel()


@contextlib.contextmanager
def _hooked(handles: list) -> Iterator[None]:
    """Run the block with the hooks ``handles`` registered, and remove them on leaving it."""
    try:
        yield
    finally:
        for h in handles:
            h.remove()


def forward_flops(module: nn.Module, *inputs: torch.Tensor) -> int:
    """FLOPs of ``module(*inputs)``, summed over its conv / linear layers (no grad, eval-free)."""
    total = 0

    def hook(m, args, out):
        nonlocal total
        total += layer_flops(m, args[0], out)

    with _hooked([m.register_forward_hook(hook) for m in module.modules() if isinstance(m, _FLOP_LAYERS)]):
        with torch.no_grad():
            module(*inputs)
    return total


def matmul_peak(n: int = 2048, repeats: int = 5, dtype: torch.dtype = torch.float32) -> float:
    """GFLOP/s of an ``n x n`` matmul in ``dtype``, best of ``repeats``."""
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    a @ b
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2 * n**3 / best / 1e9


# --------------------------------------------------------------------------- the reference loop
class ReferenceLoop:
    """The obvious GAN step, written as the DCGAN tutorial / 3D-GAN reimplementations do."""

    def __init__(self, G, D, profile: Profile, conditional: bool, l1_lambda: float, threshold: float):
        tc = profile.train
        self.G, self.D = G, D
        self.opt_g = torch.optim.Adam(G.parameters(), lr=tc.lr_g, betas=(tc.beta1, tc.beta2))
        self.opt_d = torch.optim.Adam(D.parameters(), lr=tc.lr_d, betas=(tc.beta1, tc.beta2))
        self.criterion = nn.BCEWithLogitsLoss()
        self.conditional, self.l1_lambda, self.threshold = conditional, l1_lambda, threshold
        self.bf16 = tc.precision == "bfloat16"  # the whole step under autocast, as tutorials do

    def step(self, real, cond, z):
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            return self._step(real, cond, z)

    def _step(self, real, cond, z):
        G, D, crit = self.G, self.D, self.criterion
        # (1) discriminator: real, then detached fake, each with its own backward
        self.D.zero_grad()
        d_real = D(cond, real) if self.conditional else D(real)
        d_real_loss = crit(d_real, torch.ones_like(d_real))
        fake = G(cond) if self.conditional else G(z)
        d_fake = D(cond, fake.detach()) if self.conditional else D(fake.detach())
        d_fake_loss = crit(d_fake, torch.zeros_like(d_fake))
        acc = torch.cat([(d_real > 0).float().flatten(), (d_fake < 0).float().flatten()]).mean()
        if acc.item() <= self.threshold:
            d_real_loss.backward()
            d_fake_loss.backward()
            self.opt_d.step()
        # (2) generator
        self.G.zero_grad()
        out = D(cond, fake) if self.conditional else D(fake)
        g_loss = crit(out, torch.ones_like(out))
        if self.conditional:
            g_loss = g_loss + self.l1_lambda * F.l1_loss(fake, real)
        g_loss.backward()
        self.opt_g.step()
        return g_loss.item()


# --------------------------------------------------------------------------- one measurement
def fake_data(kind: str, profile: Profile, n: int) -> TrainData:
    r = profile.data.resolution
    g = torch.Generator().manual_seed(0)
    real = torch.rand(n, 1, r, r, r, generator=g) * 2 - 1
    cond = torch.rand(n, 1, r, r, r, generator=g) * 2 - 1 if KIND_SPECS[kind].z_dim is None else None
    return TrainData(real, cond)


def measure(kind: str, profile: Profile, steps: int, d_trained: bool, budget: float = 3.0) -> dict:
    """Best step seconds of ours and of the reference, alternating, after a warm-up each."""
    spec = KIND_SPECS[kind]
    b = profile.train.batch_size
    # ours skips when the previous accuracy exceeds the threshold, the reference when the
    # current one does: 1.0 never skips, -1.0 always does (ours from its second step on).
    # -1.0 is no profile's value (d_skip_accuracy is in [0, 1]), so it goes to the rule itself.
    threshold = 1.0 if d_trained else -1.0
    torch.manual_seed(0)
    g, d = build_models(kind, profile)
    g_ref, d_ref = copy.deepcopy(g), copy.deepcopy(d)
    data = fake_data(kind, profile, 2 * b)
    ours = Trainer(spec, g, d, data, profile, seed=0)
    ours.skip = SkipRule(threshold)
    ref = ReferenceLoop(g_ref, d_ref, profile, spec.z_dim is None, spec.l1_lambda(profile), threshold)
    real, cond = data.real[:b], None if data.cond is None else data.cond[:b]
    z = None if spec.z_dim is None else torch.rand(b, spec.z_dim(profile)) * 2 - 1

    def timed(fn) -> tuple[float, float]:
        """(wall seconds, process CPU seconds) of ``fn()``."""
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        return time.perf_counter() - w0, time.process_time() - c0

    def step_ours():
        assert ours.train_step().d_skipped != d_trained or ours.step == 1

    # A first step is a warm-up (discarded) unless it is long enough that set-up costs vanish
    # in it; ours always discards it when D is skipped, as its first step trains D.
    first_ours, first_ref = timed(step_ours), timed(lambda: ref.step(real, cond, z))
    t_ours = [first_ours] if first_ours[0] > 5.0 and d_trained else []
    t_ref = [first_ref] if first_ref[0] > 5.0 else []

    # Alternate, so both see the same load; cheap steps repeat until each loop has run for
    # ``budget`` seconds (at most 10 steps), which keeps the best time robust to load spikes.
    def wanted(t):
        return len(t) < steps or (sum(w for w, _ in t) < budget and len(t) < 10)

    while wanted(t_ours) or wanted(t_ref):
        if wanted(t_ours):
            t_ours.append(timed(step_ours))
        if wanted(t_ref):
            t_ref.append(timed(lambda: ref.step(real, cond, z)))

    g_in = (z,) if cond is None else (cond,)
    with torch.no_grad():
        fake = g(*g_in)
    d_in = (real,) if cond is None else (cond, real)
    f_g, f_d = forward_flops(g, *g_in), forward_flops(d, *d_in)
    # D on: G fwd+bwd, D fwd+bwd on real and on fake, D fwd+bwd for G's loss (3 + 9).
    # D skipped: G fwd+bwd, D fwd on real, D fwd+bwd on fake for G's loss (3 + 4).
    flops = 3 * f_g + (9 if d_trained else 4) * f_d
    return {"ours": min(w for w, _ in t_ours), "ref": min(w for w, _ in t_ref),
            "ours_cpu": min(c for _, c in t_ours), "ref_cpu": min(c for _, c in t_ref), "flops": flops,
            "fwd_g": f_g, "fwd_d": f_d, "shape": tuple(fake.shape)}


def layer_times(module: nn.Module, *inputs: torch.Tensor, repeats: int = 2) -> list[dict]:
    """Best-of-``repeats`` forward time and GFLOP/s of each conv / linear layer of ``module``."""
    layers = {name: m for name, m in module.named_modules() if isinstance(m, _FLOP_LAYERS)}
    start: dict[str, float] = {}
    best: dict[str, float] = {}
    flops: dict[str, int] = {}
    shapes: dict[str, tuple] = {}

    def pre(name):
        def fn(m, args):
            start[name] = time.perf_counter()
        return fn

    def post(name):
        def fn(m, args, out):
            best[name] = min(best.get(name, float("inf")), time.perf_counter() - start[name])
            flops[name], shapes[name] = layer_flops(m, args[0], out), tuple(out.shape[1:])
        return fn

    handles = [h for name, m in layers.items()
               for h in (m.register_forward_pre_hook(pre(name)), m.register_forward_hook(post(name)))]
    with _hooked(handles), torch.no_grad():
        module(*inputs)  # warm-up
        best.clear()
        for _ in range(repeats):
            module(*inputs)
    return [{"layer": f"{name} ({type(m).__name__})", "out": shapes[name], "ms": 1e3 * best[name],
             "gflops": flops[name] / best[name] / 1e9} for name, m in layers.items()]


def lfg_layer_table(profile: Profile, batch: int) -> list[dict]:
    """Per-layer forward times of the LFG generator and discriminator, plus the generator's last
    up-convolution computed as a plain ``nn.ConvTranspose3d`` for comparison."""
    torch.manual_seed(0)
    g, d = build_models("lfg", profile)
    z = torch.rand(batch, profile.lfg.z_dim) * 2 - 1
    rows = [{**r, "layer": "G " + r["layer"]} for r in layer_times(g, z)]
    with torch.no_grad():
        field = g(z)
        x = g.ups(g.project_norm(g.project(z).view(batch, -1, 4, 4, 4)))  # input of the last layer
    last = g.out[0]
    plain = nn.ConvTranspose3d(last.in_channels, last.out_channels, last.kernel_size, stride=last.stride,
                               padding=last.padding, output_padding=last.output_padding, bias=last.bias is not None)
    rows += [{**r, "layer": "G out.0 as nn.ConvTranspose3d"} for r in layer_times(plain, x)]
    rows += [{**r, "layer": "D " + r["layer"]} for r in layer_times(d, field)]
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", default="smoke,cpu,paper")
    parser.add_argument("--kinds", default="lfg,hfg,voxel")
    parser.add_argument("--steps", type=int, default=2, help="least timed steps per loop (after one warm-up)")
    parser.add_argument("--budget", type=float, default=3.0, help="seconds per loop that cheap steps repeat for")
    parser.add_argument("--paper-batch", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--precisions", default="float32",
                        help="comma-separated train.precision values to time (float32, bfloat16); the "
                             "reference loop runs under the same autocast")
    parser.add_argument("--layers", action=argparse.BooleanOptionalAction, default=None,
                        help="the per-layer table of the paper LFG (default: when paper is among --profiles)")
    parser.add_argument("--json", type=Path, default=None)
    args = parse_with_quick(parser, argv, {"profiles": "smoke", "steps": 1, "budget": 0.0, "layers": True,
                                                 "paper_batch": 1})
    torch.set_num_threads(args.threads)
    t_start = time.perf_counter()
    peak = matmul_peak()
    precisions = args.precisions.split(",")
    bf16_peak = matmul_peak(dtype=torch.bfloat16) if "bfloat16" in precisions else None
    print(f"torch {torch.__version__}, {machine()}, {args.threads} threads; "
          f"float32 matmul 2048^2: {peak:.1f} GFLOP/s"
          + (f"; bfloat16: {bf16_peak:.1f} GFLOP/s" if bf16_peak else "") + "\n")
    print("| profile | model | precision | batch | GFLOP/step | D | ours s | ref s | ref/ours | ref/ours CPU time "
          "| ours GFLOP/s | % float32 peak |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    results = []
    for pname in args.profiles.split(","):
        profile = load_profile(pname)
        modes = (True,)
        if pname == "paper":
            profile = dataclasses.replace(profile, train=dataclasses.replace(profile.train,
                                                                             batch_size=args.paper_batch))
        else:
            modes = (True, False)
        for kind, precision, d_trained in itertools.product(args.kinds.split(","), precisions, modes):
            at = dataclasses.replace(profile, train=dataclasses.replace(profile.train, precision=precision))
            r = measure(kind, at, args.steps, d_trained, args.budget)
            gfs = r["flops"] / r["ours"] / 1e9
            row = {"profile": pname, "kind": kind, "precision": precision, "batch": profile.train.batch_size,
                   "d_trained": d_trained, **r, "gflops_ours": gfs, "gflops_ref": r["flops"] / r["ref"] / 1e9,
                   "peak": peak, "peak_bfloat16": bf16_peak}
            results.append(row)
            print(f"| {pname} | {kind} | {precision} | {row['batch']} | {r['flops'] / 1e9:.2f} | "
                  f"{'on' if d_trained else 'skip'} | {r['ours']:.3f} | {r['ref']:.3f} | "
                  f"{r['ref'] / r['ours']:.2f} | {r['ref_cpu'] / r['ours_cpu']:.2f} | {gfs:.1f} | "
                  f"{100 * gfs / peak:.0f} |", flush=True)
    if "lfg" in args.kinds.split(",") and (args.layers or (args.layers is None and "paper" in args.profiles.split(","))):
        print(f"\nPaper LFG forward passes, batch {args.paper_batch}, per layer:\n")
        print("| layer | output | ms | GFLOP/s |")
        print("|---|---|---|---|")
        for row in lfg_layer_table(load_profile("paper"), args.paper_batch):
            print(f"| {row['layer']} | {row['out']} | {row['ms']:.1f} | {row['gflops']:.1f} |")
    peak_end = matmul_peak()
    print(f"\nfloat32 matmul 2048^2 at the end: {peak_end:.1f} GFLOP/s (start {peak:.1f}); "
          f"% peak above is of the start's")
    print(f"total {time.perf_counter() - t_start:.0f} s")
    write_json(args.json, results)


if __name__ == "__main__":
    main()
