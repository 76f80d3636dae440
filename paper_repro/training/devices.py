"""Where training and sampling run: the device, and the process group under ``torchrun``.

:func:`resolve_device` is the one place that turns a ``--device`` value into a
``torch.device``: ``None`` / ``"auto"`` picks CUDA when present, else the CPU; a CUDA device
asked for on a machine without CUDA (or beyond its device count) is a
:class:`DeviceError`, raised before any work, instead of a failure deep inside the first
``.to(device)``.

Multi-process training: launched by ``torchrun`` (``RANK``/``WORLD_SIZE`` in the
environment), :func:`distributed` joins the process group (gloo on CPU, nccl on CUDA; on CUDA
each rank takes ``cuda:LOCAL_RANK``) and yields this process's :class:`DistContext`.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from typing import Iterator

import torch
import torch.distributed as dist

from ..errors import ReproError

__all__ = ["DeviceError", "DistContext", "resolve_device", "distributed", "barrier"]


class DeviceError(ReproError, ValueError):
    """A device name that torch does not know, or a device this machine does not have."""


def resolve_device(device: str | torch.device | None) -> torch.device:
    """The ``torch.device`` to run on.

    Parameters
    ----------
    device : ``None`` or ``"auto"`` (CUDA when present, else the CPU), or a torch device
        name such as ``"cpu"``, ``"cuda"``, ``"cuda:1"``, or a ``torch.device``.

    Raises
    ------
    DeviceError
        an unknown name, or CUDA asked for where it is not available.
    """
    if device is None or device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise DeviceError(f"unknown device {device!r} (expected cpu, cuda, cuda:N or auto): {exc}") from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise DeviceError(f"device {device!r} asked for, but CUDA is not available on this machine "
                              f"(torch {torch.__version__}); use --device cpu")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise DeviceError(f"device {device!r} asked for, but this machine has "
                              f"{torch.cuda.device_count()} CUDA device(s)")
    return dev


@dataclass(frozen=True)
class DistContext:
    """This process's place in a (possibly single-process) run."""

    device: torch.device
    rank: int = 0
    world_size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


@contextlib.contextmanager
def distributed(device: str | torch.device | None) -> Iterator[DistContext]:
    """Join the process group when launched by ``torchrun`` (``WORLD_SIZE`` > 1)."""
    dev = resolve_device(device)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        yield DistContext(dev)
        return
    if dev.type == "cuda":
        dev = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        torch.cuda.set_device(dev)
    created = not dist.is_initialized()
    if created:
        dist.init_process_group("nccl" if dev.type == "cuda" else "gloo")
    try:
        yield DistContext(dev, dist.get_rank(), dist.get_world_size())
    finally:
        if created:
            dist.destroy_process_group()


def barrier(ctx: DistContext) -> None:
    """Wait for every rank (nothing to do in a single process)."""
    if ctx.world_size > 1:
        dist.barrier()
