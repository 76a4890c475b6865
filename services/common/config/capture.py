"""Capture parameters: background model, motion threshold, colour statistics, watchdog."""
from __future__ import annotations

from pydantic import Field

from .base import Model


class CaptureParams(Model):
    alpha: float = Field(0.2, ge=0.0, le=1.0, description="Background blend weight of the old background (paper eq. 3).")
    beta_s: float = Field(240.0, gt=0.0, description="Background update interval in seconds (paper: 4 min).")
    diff_threshold: int = Field(25, ge=1, le=255, description="Grey-level difference for a pixel to count as motion.")
    min_blob_px: int = Field(4, ge=0, description="Connected motion blobs smaller than this are noise.")
    lighting_change_fraction: float = Field(
        0.5, gt=0.0, le=1.0, description="If more than this fraction of the frame changes at once, treat it as a lighting change and re-learn the background."
    )
    hist_grid: tuple[int, int] = Field((8, 6), description="Cells (columns, rows) of the coarse HSV histograms for colour learning.")
    stall_timeout_s: float = Field(5.0, gt=0.0, description="No frame for this long: the source is stalled and is reopened.")
    reconnect_backoff_s: tuple[float, float] = Field((0.5, 30.0), description="Reconnect backoff: first and largest delay in seconds.")
