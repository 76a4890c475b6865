"""Baselines that eldercare's benchmarks compare with, run on the same simulated data.

- :mod:`.paper_loop`: the 2009 evolutive tracker written as the paper describes it, one Python
  loop per individual (the reference for the speed-up of ``services.tracker``);
- :mod:`.triangulate`: per-camera motion-blob centroids triangulated across camera pairs
  (``cv2.triangulatePoints``) plus nearest-neighbour tracking: the 2D-then-3D approach the
  paper argues against;
- :mod:`.aspect_ratio`: the single-camera fall detector of the classic literature, the largest
  blob's bounding box wider than tall for a while;
- :mod:`.common`: a scenario rendered once and fed, frame by frame, to capture (and to our
  tracker or the loop tracker), with the scoring helpers shared by all of them.

Each baseline takes what our tracker takes (one :class:`~services.common.schema.MaskFrame` per
camera per step) and answers in our formats (track dicts as ``Track.to_dict()``, alarm changes
as ``AlarmChange.to_json()``), so ``services.replay.evaluate`` scores all of them with the same code.
"""
