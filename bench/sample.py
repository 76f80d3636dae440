"""Time the test-time chain per shape: z -> field, field -> mesh, mesh -> PNG, and all three.

    .venv/bin/python bench/sample.py [--n 8] [--batch-size 8] [--size 512] [--profiles cpu,cpu64,paper] [--quick]

Generators are randomly initialised (their cost does not depend on the weights). A random
network's field is noise whose zero set ranges from a few to ~250k triangles, far from a
trained model's shape, so meshing and rendering are timed twice: on those generated fields (worst
case) and on procedural shapes' SDFs scaled like training data (what trained models give).
``cpu64`` is the cpu profile's widths with one more up-convolution, for a 64^3 cpu model.

Prints a markdown table; ``--json PATH`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from paper_repro.config import CATEGORIES, load_profile
from paper_repro.data.procedural import make_shape
from paper_repro.geometry import mesh_to_sdf, normalize_mesh, scale_sdf
from paper_repro.mesh import field_to_mesh
from paper_repro.models import build_models
from paper_repro.render import Renderer
from paper_repro.sampling import Sampler

from _common import machine, parse_with_quick, write_json  # bench/_common.py


def bench_profile(name: str):
    """The profile to time: a shipped one, or ``cpu64`` (cpu widths at 64^3)."""
    if name != "cpu64":
        return load_profile(name)
    wider = {"channels": [256, 128, 64, 32]}
    cpu64 = load_profile("cpu", data={"resolution": 64}, spectral={"cutoff": 8}, lfg=wider, voxel=wider)
    return dataclasses.replace(cpu64, name="cpu64")


def per_shape(fn, items) -> float:
    """Mean seconds of ``fn(item)`` over ``items``, after one untimed warm-up call."""
    fn(items[0])
    t0 = time.perf_counter()
    for item in items:
        fn(item)
    return (time.perf_counter() - t0) / len(items)


def procedural_fields(resolution: int, truncation: float, n: int) -> list[np.ndarray]:
    fields = []
    for i in range(n):
        shape = make_shape(CATEGORIES[i % len(CATEGORIES)], i // len(CATEGORIES))
        vertices, _ = normalize_mesh(shape.vertices)
        fields.append(scale_sdf(mesh_to_sdf(vertices, shape.faces, resolution), truncation).astype(np.float32))
    return fields


def run(name: str, n: int, batch_size: int, size: int, renderer: Renderer) -> dict:
    profile = bench_profile(name)
    torch.manual_seed(0)
    lfg, _ = build_models("lfg", profile)
    hfg, _ = build_models("hfg", profile)
    sampler = Sampler(lfg, hfg, profile=profile, batch_size=batch_size)
    z = sampler.sample_z(n, seed=0)
    sampler.run(z[:batch_size])  # warm-up
    t0 = time.perf_counter()
    stages = sampler.run(z)
    generate = (time.perf_counter() - t0) / n

    generated = [stages.final[i] for i in range(n)]
    shapes = procedural_fields(profile.data.resolution, profile.data.truncation, min(n, 6))
    row = {"profile": name, "resolution": profile.data.resolution, "z_to_field": generate}
    for label, fields in (("generated", generated), ("shape", shapes)):
        meshes = [field_to_mesh(f) for f in fields]
        row[f"faces_{label}"] = int(np.mean([len(m.faces) for m in meshes]))
        row[f"field_to_mesh_{label}"] = per_shape(field_to_mesh, fields)
        row[f"mesh_to_png_{label}"] = per_shape(renderer.render, meshes)
        row[f"chain_{label}"] = generate + row[f"field_to_mesh_{label}"] + row[f"mesh_to_png_{label}"]
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=8, help="shapes per profile")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--size", type=int, default=512, help="image side in pixels")
    parser.add_argument("--profiles", default="cpu,cpu64,paper")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parse_with_quick(parser, argv, {"n": 2, "batch_size": 2, "size": 64, "profiles": "smoke"})
    rows = []
    with Renderer(size=(args.size, args.size)) as renderer:
        for name in args.profiles.split(","):
            rows.append(run(name.strip(), args.n, args.batch_size, args.size, renderer))
    print(f"\n{machine()}, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, batch {args.batch_size}, {args.size}^2 PNG; seconds per shape\n")
    print("| profile | R | z->field | field->mesh (gen / shape) | mesh->PNG (gen / shape) | chain (gen / shape) | faces (gen / shape) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['profile']} | {r['resolution']}^3 | {r['z_to_field']:.3f} "
              f"| {r['field_to_mesh_generated']:.3f} / {r['field_to_mesh_shape']:.3f} "
              f"| {r['mesh_to_png_generated']:.3f} / {r['mesh_to_png_shape']:.3f} "
              f"| {r['chain_generated']:.3f} / {r['chain_shape']:.3f} "
              f"| {r['faces_generated']} / {r['faces_shape']} |")
    write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
