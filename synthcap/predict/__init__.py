"""Inference: the whole pipeline (PVH, IMU solve, LSTMs, fusion) per frame or per take."""

from synthcap.predict.pipeline import (
    AVERAGED, DENSE, IMU_LSTM, PVH, PVH_LSTM, ROWS, SOLVED_IMU, PipelineCheckpoints, PosePipeline, write_predictions,
)
from synthcap.predict.vision_process import VisionProcess

__all__ = ["AVERAGED", "DENSE", "IMU_LSTM", "PVH", "PVH_LSTM", "ROWS", "SOLVED_IMU", "PipelineCheckpoints",
           "PosePipeline", "VisionProcess", "write_predictions"]
