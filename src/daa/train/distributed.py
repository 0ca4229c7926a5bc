"""Processes launched by `torchrun`: who am I, which device, and the few collectives used.

One process per device. `torchrun --nproc_per_node=G` sets RANK, WORLD_SIZE and LOCAL_RANK;
without them this is a single process and every helper is a no-op. NCCL on CUDA, gloo on
CPU (the tests run 2 CPU processes). Models are wrapped in DistributedDataParallel, or with
FSDP2 (`fully_shard`) when the config asks for it (the paper preset's 350M parameters fit
one GPU, FSDP only saves memory).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn

from daa.errors import ConfigError

STRATEGIES = ("ddp", "fsdp")


@dataclass(frozen=True)
class DistEnv:
    """This process's place among the training processes."""

    rank: int = 0
    """Global rank (0 logs, checkpoints and builds the training views)."""
    world: int = 1
    """Number of processes."""
    local_rank: int = 0
    """Rank on this node; picks the GPU."""
    device: torch.device = torch.device("cpu")
    """The device this process trains on."""

    @property
    def distributed(self) -> bool:
        return self.world > 1

    @property
    def main(self) -> bool:
        return self.rank == 0


DEVICES = "cpu, cuda or cuda:N"
"""The devices training runs on."""


def check_device(device: str | None, flag: str = "--device") -> torch.device | None:
    """`device` as a torch.device, or a ConfigError naming `flag` when it is no device, not
    one training runs on, or not on this machine. None (pick one) stays None."""
    if device is None:
        return None
    where = f"{flag} {device!r}"
    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ConfigError(f"{where}: not a device; use {DEVICES}") from e
    if dev.type not in ("cpu", "cuda"):
        raise ConfigError(f"{where}: not a device daa trains on; use {DEVICES}")
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"{where}: CUDA is not available on this machine; use cpu")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ConfigError(f"{where}: this machine has {torch.cuda.device_count()} GPU(s), "
                              f"cuda:0 to cuda:{torch.cuda.device_count() - 1}")
    return dev


def pick_device(device: str | None = None, flag: str = "--device") -> torch.device:
    """The device to run on: `device` checked as `check_device` does, or, for None or
    "auto", CUDA where this machine has it and the CPU otherwise."""
    if device in (None, "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return check_device(device, flag)


def init(device: str | None = None) -> DistEnv:
    """Join the process group torchrun describes (if any) and pick this process's device."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    want = pick_device(device, "device")
    if want.type == "cuda":
        dev = torch.device("cuda", local if world > 1 else want.index or 0)
        torch.cuda.set_device(dev)
    else:
        dev = want
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if dev.type == "cuda" else "gloo"
        dist.init_process_group(backend, rank=rank, world_size=world,
                                device_id=dev if dev.type == "cuda" else None)
    return DistEnv(rank, world, local, dev)


def shutdown(env: DistEnv) -> None:
    if env.distributed and dist.is_initialized():
        dist.destroy_process_group()


def barrier(env: DistEnv) -> None:
    if env.distributed:
        dist.barrier()


def mean_over_processes(env: DistEnv, values: torch.Tensor) -> torch.Tensor:
    """The element-wise mean of `values` over every process (itself when alone)."""
    if not env.distributed:
        return values
    out = values.detach().clone()
    dist.all_reduce(out, op=dist.ReduceOp.SUM)
    return out / env.world


def sum_over_processes(env: DistEnv, values: torch.Tensor) -> torch.Tensor:
    if not env.distributed:
        return values
    out = values.detach().clone()
    dist.all_reduce(out, op=dist.ReduceOp.SUM)
    return out


def wrap(module: nn.Module, env: DistEnv, strategy: str = "ddp") -> nn.Module:
    """`module` ready for data-parallel training: DDP or FSDP2 across processes, else as is."""
    if strategy not in STRATEGIES:
        raise ConfigError(f"unknown distributed strategy {strategy!r}; valid: {', '.join(STRATEGIES)}")
    if not env.distributed:
        return module
    if strategy == "fsdp":
        import warnings

        from torch.distributed.fsdp import fully_shard

        # The networks return views (e.g. `squeeze`); nothing downstream changes them in place.
        warnings.filterwarnings("ignore", message="FSDP2-wrapped module .* returned a view tensor")

        for child in module.children():
            fully_shard(child)
        return fully_shard(module)
    ids = [env.device.index] if env.device.type == "cuda" else None
    return nn.parallel.DistributedDataParallel(module, device_ids=ids)


def unwrap(module: nn.Module) -> nn.Module:
    """The model inside a DDP wrapper (FSDP2 shards in place and needs no unwrapping)."""
    return module.module if isinstance(module, nn.parallel.DistributedDataParallel) else module
