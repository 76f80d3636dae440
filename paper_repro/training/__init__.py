"""Adversarial training of the LFG, the HFG and the voxel 3D-GAN baseline (paper Sec. 4.3).

In the order a run goes through them:

- :mod:`~paper_repro.training.kinds`: how each model kind (:data:`paper_repro.kinds.KINDS`)
  trains (:data:`KIND_SPECS`): its training tensors;
- :mod:`~paper_repro.training.gan`: the losses, the discriminator-skip rule, the data order and
  one training step (:class:`Trainer`);
- :mod:`~paper_repro.training.loop`: a whole run, :func:`train` and :func:`train_on_arrays`;
- :mod:`~paper_repro.training.runs`: the run folder, its rules (resume, overwrite, one
  writer) and ``log.csv``;
- :mod:`~paper_repro.training.checkpoint`: ``checkpoint.pt`` and ``generator.pt``, written
  atomically, read with ``weights_only=True``, checked; :func:`load_generator` for inference;
- :mod:`~paper_repro.training.devices`: :func:`resolve_device` (also used by sampling) and
  the ``torchrun`` process group.

Every public name of those modules is re-exported here, so ``from paper_repro.training import
load_checkpoint`` works.

Example
-------
>>> from paper_repro.config import load_profile
>>> from paper_repro.training import train
>>> result = train("lfg", load_profile("cpu64"), "chair", "runs/lfg-chair")  # doctest: +SKIP
>>> result.checkpoint                                                  # doctest: +SKIP
PosixPath('runs/lfg-chair/checkpoint.pt')
"""

from .checkpoint import (
    CHECKPOINT_FORMAT,
    FORMAT_VERSION,
    RESUMABLE_CHANGES,
    UNUSED_BY_KIND,
    WEIGHTS_FORMAT,
    CheckpointError,
    CheckpointNotFoundError,
    CorruptCheckpointError,
    capture_rng,
    check_resumable,
    export_weights,
    load_checkpoint,
    load_generator,
    load_module_state,
    restore_rng,
    sampling_state,
    save_checkpoint,
    state_fingerprint,
)
from .devices import DeviceError, DistContext, resolve_device
from .gan import EMA, EpochSampler, SkipRule, StepStats, Trainer, TrainingDiverged, discriminator_accuracy, gan_loss
from .kinds import KIND_SPECS, KindSpec, TrainData, frequency_pair_data, occupancy_data, scaled_sdf_data
from .loop import TrainingDataError, TrainResult, run_seed, train, train_on_arrays
from .runs import (
    LOG_COLUMNS,
    RUN_FILES,
    NothingToResumeError,
    RunExistsError,
    RunLog,
    check_run_start,
)

from .devices import distributed, barrier
from .runs import run_folder_lock
from . import checkpoint, devices, gan, kinds, loop, runs

#: What the modules export, together.
__all__ = [*checkpoint.__all__, *devices.__all__, *gan.__all__, *kinds.__all__, *loop.__all__, *runs.__all__]
