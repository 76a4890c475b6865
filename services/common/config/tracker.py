"""Tracker parameters (paper section III); defaults are the paper's values where it gives them."""
from __future__ import annotations

from pydantic import Field

from .base import Model
from .body import BodyParams


class TrackerParams(Model):
    explorers: int = Field(400, ge=10, description="Individuals in the explorer race.")
    race_size: int = Field(50, ge=5, description="Individuals per tracking race.")
    abduction_fraction: float = Field(0.5, ge=0.0, le=1.0, description="Share of explorers placed by abduction along motion rays (rest: uniform random mutation).")
    elite_fraction: float = Field(0.2, ge=0.0, le=1.0, description="Share of a race kept by elitism each iteration; the rest is thermal noise around them.")
    thermal_sigma_m: tuple[float, float, float] = Field((0.08, 0.08, 0.15), description="Gaussian thermal noise (x, y, z) in metres.")
    birth_threshold: float = Field(0.8, ge=0.0, le=1.0, description="Explorer motion fitness needed to found a race.")
    birth_min_cameras: int = Field(3, ge=1, description="A race is founded only where at least this many cameras (of those online) see the explorer.")
    claim_radius_m: float = Field(0.35, gt=0.0, description="Around each tracked person, the image area (from the floor to their top) whose motion is theirs: it cannot found another race.")
    death_threshold: float = Field(0.15, ge=0.0, le=1.0, description="Best fitness of a race below this counts towards its death.")
    view_support: float = Field(0.3, ge=0.0, le=1.0, description="A camera supports a race when its eq. 4 value at the race's best individual reaches this.")
    min_views: int = Field(2, ge=1, description="A race supported by fewer cameras than this (of those online) counts towards its death: one view is no 3D evidence.")
    unseen_publish_s: float = Field(0.2, ge=0.0, description="A race without evidence (best fitness under the death threshold, or masks unreliable) is published this long; after that it lives on unpublished until it dies or is seen again.")
    death_after_s: float = Field(1.5, gt=0.0, description="A race whose best fitness stays under the death threshold this long dies.")
    race_radius_m: float = Field(0.5, gt=0.0, description="Individuals further than this (x-y) from their race's position get no fitness: a race stays on one person.")
    still_motion: float = Field(0.3, ge=0.0, le=1.0, description="A race whose best motion support is below this is still: colour alone carries it.")
    still_radius_m: float = Field(0.3, gt=0.0, description="A still race stays within this distance (x-y) of where it became still: colour alone cannot move a track.")
    cover_radius_m: float = Field(0.8, gt=0.0, description="An explorer closer than this (in x-y) to a race is covered by it.")
    limb_reach_m: float = Field(1.2, ge=0.0, description="A new race further than cover_radius_m but within this (x-y) of a confirmed race that walked (one that has not may be on a ghost), and joined to the race's point through the visual hull (every camera that sees the segment between them, at least birth_min_cameras and 2, supports every point of it with motion at view_support; with fewer cameras online nothing is joined), is part of that person (legs stretched out, a body getting up off a sofa or the floor): it is not confirmed (published) while joined, and a merge with a published race keeps the published one. 0: off.")
    limb_samples: int = Field(10, ge=1, description="Points of that segment tested (evenly spaced between its ends; 10 over 1.2 m: one every 11 cm, about a limb's width).")
    merge_radius_m: float = Field(0.5, gt=0.0, description="Two races closer than this (in x-y) are merged.")
    colour_bin_fraction: float = Field(0.35, gt=0.0, le=1.0, description="HSV histogram bins above this share define a race's colour (paper: 35 %).")
    max_colour_cover: float = Field(0.15, gt=0.0, le=1.0, description="A colour model matching more than this fraction of the cameras' views (median) is dropped: it learned the floor or a wall, not a person.")
    colour_relearn_s: float = Field(3.0, gt=0.0, description="Interval at which a race's colour is re-learned from its fittest individuals.")
    neighbourhood_px: int = Field(5, ge=1, description="Side of the square neighbourhood counted around a projected individual (paper: 5).")
    drop_worst_camera: bool = Field(True, description="Leave out the worst camera of a point seen by three or more (robust to occlusion and one bad camera).")
    weight_power: float = Field(1.0, gt=0.0, description="Race position = mean of individuals weighted by fitness**power (paper: 1).")
    confirm_s: float = Field(0.3, ge=0.0, description="A new race is published as a track once it kept good fitness this long; unconfirmed races die this fast.")
    lying_merge_radius_m: float = Field(1.2, gt=0.0, description="Two low races (lying, or top under body.lying_top_m) whose tops are within body.rival_above_m of each other, closer than this (x-y), merge: one body on the floor, a bed or a sofa (a race on a lying body's cells merges at once: body.merge_below_m).")
    merge_after_s: float = Field(1.0, ge=0.0, description="Races closer than merge_radius_m for this long merge (people crossing stay apart).")
    max_races: int = Field(8, ge=1, description="At most this many tracking races in a room.")
    ghost_window_s: float = Field(2.0, ge=0.0, description="A race that has not walked anywhere (body.travelled_m) dies when capture healed a ghost blob under it, where it had motion within this long before and has none now, in min_views cameras within this long: it stood on what the background held of someone gone. 0: off.")
    iterations_per_frame: int = Field(1, ge=1, description="Iterations of the evolutive algorithm per set of masks.")
    body: BodyParams = Field(default_factory=BodyParams, description="Where the published point sits and in what posture (the body model, services/tracker/body.py).")
    seed: int | None = Field(None, description="Random seed (None: from the OS).")
