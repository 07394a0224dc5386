"""Staged training of the fusion model (paper Sec. 3.1, 3.5, 3.6): stream nets, LSTMs,
fusion, optional end-to-end fine-tuning; one generic loop (:class:`Trainer`)."""

from synthcap.models.checkpoint import load_model
from synthcap.training.stages import STAGE_BUILDERS, build_task, run_stage
from synthcap.training.trainer import Task, Trainer, checkpoint_path

__all__ = ["Task", "Trainer", "checkpoint_path", "build_task", "run_stage", "load_model", "STAGE_BUILDERS"]
