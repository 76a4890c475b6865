"""Body model parameters (the site's ``rooms[].tracker.body``): where the tracker publishes a
person's point and in what posture (services/tracker/body.py; docs/TRACKER.md, "The body model").

The defaults are set from anthropometry (stature, torso depth), the probe grids' resolution and
the speeds of walking and falling; an installer changes them only for an unusual room or camera set.
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from .base import Model


class BodyParams(Model):
    # ------------------------------------------------------------------ the published point
    position_model: Literal["torso", "mean"] = Field(
        "torso", description="Height of the published point: 'mean' is the paper's fitness-weighted mean (the middle of the visual hull); 'torso' estimates the torso centre from the top of the race (see docs/TRACKER.md).")
    centre_probe: bool = Field(True, description="For a person standing or sitting (not walking, not lying), publish the x-y of the middle of their visual hull, probed once per frame, instead of the race's fitness-weighted mean (inside the hull the fitness saturates, so a race that lagged behind someone who stopped stays off-centre); also enables the stoop and lying probes. false: the paper's mean.")
    lead_s: float = Field(0.1, ge=0.0, le=0.5, description="Publish the x-y position this far ahead along the race's velocity (compensates the lag of the race behind a walking person).")
    head_to_torso_m: float = Field(0.5, gt=0.0, description="'torso' model: the torso centre sits this far below the top of an upright person (until their stature is known)...")
    torso_depth_fraction: float = Field(0.315, gt=0.0, lt=1.0, description="... once the person has walked and their stature (the top of a walking person) is known: this fraction of it below the top (anthropometry: the torso centre is at about 69 % of the stature)...")
    seated_torso_fraction: float = Field(0.4, gt=0.0, lt=1.0, description="... a person seated (upright and still, the bottom of their hull under the torso seat_min_m over the floor at least) whose stature is not known: the torso centre is this fraction of the way from the seat to the top (anthropometry: sitting height is 52 % of the stature, the torso centre 31 % of it under the top) ...")
    seat_min_m: float = Field(0.2, ge=0.0, description="... where the seat is the median bottom of the hull's support under the chest along a column through the centre and a ring of seat_ring_m round it (someone standing: their legs reach the floor) ...")
    seat_max_m: float = Field(0.7, gt=0.0, description="... and no higher than this (a chair, a sofa, a bed's edge, a stool: 0.35-0.7 m; higher, the bottom is more likely furniture that hides a standing person's legs from two views: a counter, a sofa's back) ...")
    seat_ring_m: float = Field(0.1, gt=0.0, description="... of this radius (inside the seated body: the thighs, not the shins in front of the seat) ...")
    seat_lap_m: tuple[float, ...] = Field((0.05, 0.1, 0.15), min_length=1, description="... and with a lap on it: the largest section of the hull (the centre probe's grid, motion) at these heights over the seat (the thighs, reaching forward) is larger than the section at the chest ...")
    seat_lap_min_m2: float = Field(0.06, ge=0.0, description="... and than this (a standing person whose feet the masks lost, taken into the background or the floor's colour, ends over the floor too; their legs' section there is 0.04 m2 for an adult, a seated lap 0.09) ...")
    seat_smoothing_s: float = Field(1.0, gt=0.0, description="... the person is taken to sit on it as frames find them so over about this long (a share 0-1 of the way from the default depth to the seated point; frames whose hull reaches the floor, standing or getting up, take it back as fast as the top is smoothed). Never higher than the default depth puts the torso.")
    torso_fraction: float = Field(0.5, gt=0.0, le=1.0, description="... and at least at this fraction of the top's height (a person lying down).")
    stoop_torso_depth_m: float = Field(0.22, gt=0.0, description="'torso' model, a person bending down (the section of their hull stoop_depth_m under its top is a back, not a head): the torso centre sits this far below the top.")
    lying_torso_fraction: float = Field(0.3, gt=0.0, lt=0.5, description="'torso' model, a person lying down (a long body in the top of its hull): the torso centre is this fraction of the body's length from its head end...")
    lying_torso_depth_m: float = Field(0.25, gt=0.0, description="... and this far below the top of the hull (on the floor or on a bed), or at the middle of the body's hull in height where that is lower (a sofa's back leaves two views, whose hull's top is too high); also for a race whose top is under lying_top_m whose body the probe does not find.")
    min_z_m: float = Field(0.04, ge=0.0, description="No published point, and no lying probe level, is lower than this.")

    # ------------------------------------------------------------------ the top and the stature
    max_height_m: float = Field(2.1, gt=0.5, description="Nobody is taller: the height probe stops here.")
    top_smoothing_s: float = Field(0.25, ge=0.0, description="Time constant of the smoothing of the race's top height (and of a lying body's height).")
    top_reach_m: tuple[float, ...] = Field((0.15, 0.3), description="The top of someone standing or sitting still is also probed along columns on rings of these radii round the race (8 each) ...")
    top_missed_m: float = Field(0.2, ge=0.0, description="... and where the highest of them (nearer this race than any other) is this much over the race's own column (and over upright_min_top_m), it is the person's top: the race sits on a part of them (a seated person's lap, seen by every camera while the chair's back hides their back from some) and its column misses their upper body.")
    reach_after_lying_s: float = Field(3.0, ge=0.0, description="... but not for a race that found a body lying down this recently (the hull over someone lying on a sofa is a wedge whose peak, lifted over lying_max_top_m, made their race on their legs someone sitting there).")
    top_gap_m: float = Field(0.1, ge=0.0, description="The longest unsupported stretch of the top probe's column that is bridged (the neck, which can fall under the support threshold for a step or two).")
    probe_step_m: float = Field(0.05, gt=0.0, description="Resolution of every probe: the top's column and the centre and lying grids.")
    saturation: float = Field(0.9, gt=0.0, le=1.0, description="A probe point is inside a person's visual hull where the motion fitness reaches this share in every camera that sees it (two at least).")
    walking_speed: float = Field(0.3, gt=0.0, description="m/s: a race faster than this is walking (its top is the stature; the centre probe leaves it to the race mean).")
    upright_min_top_m: float = Field(1.0, gt=0.0, description="A top over this is someone upright or sitting up (the stoop probe's and the stature's minimum).")
    standing_fraction: float = Field(0.85, gt=0.0, le=1.0, description="A race whose top is this fraction of the stature is standing (where they stand is where their feet will be if they fall).")
    default_stature_m: float = Field(1.6, gt=0.5, description="An adult's stature, until the person's own is known.")
    stature_min_samples: int = Field(30, ge=1, description="The lying probe trusts a stature learned over this many frames of walking (2 s at 15 fps); a shorter one does not outweigh a seat found under a still person (the seat rule places them).")
    walked_frames: int = Field(8, ge=1, description="A race that walked upright this many frames is a person (capture heals no outline ghost under it) ...")
    travelled_m: float = Field(0.5, ge=0.0, description="... and one that also got this far from where it started walking went somewhere: a person for the ghosts of whom capture looks (colour ghosts) and whom no ghost healed under it ends (a race converging on a ghost moves fast at birth, but not far).")
    walk_top_speed: float = Field(0.25, gt=0.0, description="m/s: a walk's (smoothed) top moves at 0.1-0.2 m/s. While it rises faster the person is getting up (from a chair or the floor) and no stature sample is taken; a sample taken while it sinks faster is a sit-down's: such a stature does not set a still person's torso depth until the race has travelled.")

    # ------------------------------------------------------------------ standing and sitting: the centre and stoop probes
    lying_top_m: float = Field(0.6, gt=0.0, description="A race whose top is lower than this is someone lying down (the centre probe leaves it to the lying probe; two such races merge within the tracker's lying_merge_radius_m).")
    centre_half_m: float = Field(0.4, gt=0.0, description="The centre probe's grid reaches this far round the race (x and y).")
    centre_levels: tuple[float, ...] = Field((0.7, 0.85), min_length=1, description="... at these fractions of the person's height (chest and shoulders: a sitter's legs reach forward).")
    centre_min_points: int = Field(6, ge=1, description="The centre is published only from at least this many points inside the hull.")
    centre_min_area_m2: float = Field(0.025, ge=0.0, description="A region smaller than this per level (half the chest section of a slim adult) was cut by a view that sees only part of the person (furniture or someone else in front): that view is left out.")
    stoop_depth_m: float = Field(0.18, gt=0.0, description="The section of an upright person's hull this far under its top is their head (a few hundred cm^2); of someone bending down, their back ...")
    stoop_min_area_m2: float = Field(0.07, gt=0.0, description="... a person whose top is over upright_min_top_m with a section this large there is stooping.")

    # ------------------------------------------------------------------ lying down: the lying probe
    lying_max_top_m: float = Field(1.0, gt=0.0, description="Races whose top is under this (on the floor, a bed or a sofa) are probed for a body lying down ...")
    lying_keep_m: float = Field(0.15, ge=0.0, description="... and a race whose body was found in the last hold_s up to this much over it: the top of someone lying on a high sofa or bed sits at the limit and flickers across it (a 1.86 m man on a 0.52 m sofa: 0.93-1.07 m), and each frame over it made them someone sitting up (whose head end is where their upper body was); no more than hold_rise_m over its top while the body was found, smoothed over hold_s (someone getting up is not held) ...")
    falling_speed: float = Field(1.0, gt=0.0, description="... unless faster than this (m/s): falling or getting up, left to the race mean.")
    lying_half_m: float = Field(1.3, gt=0.0, description="The lying probe's grid reaches this far round the race (x and y) ...")
    lying_depths_m: tuple[float, ...] = Field((0.08, 0.16, 0.24, 0.32, 0.4), min_length=1, description="... at these depths under its top.")
    lying_min_area_m2: float = Field(0.1, ge=0.0, description="A body's cells per level under this: a view is cut, leave it (or a pair of views) out.")
    lying_min_length_m: float = Field(1.0, gt=0.0, description="A body lying down is this long at least ...")
    lying_min_aspect: float = Field(2.5, gt=1.0, description="... and this many times as long as wide ...")
    lying_keep_aspect: float = Field(2.0, gt=1.0, description="... or this many, for a race whose body was found in the last hold_s on furniture (top over lying_top_m: on a sofa against a wall the hull from the views left is 0.65-0.75 m wide for a 1.5 m body, and the aspect flickers across lying_min_aspect; on the floor every view sees the body).")
    lying_length_of_stature: float = Field(0.92, gt=0.0, le=1.0, description="The hull of a body lying down is this fraction of the person's stature long (feet, head): the torso is placed as on a body this long.")
    body_margin_m: float = Field(0.15, ge=0.0, description="A lying body's box (where no other race is born) reaches this far beyond its cells.")
    rival_above_m: float = Field(0.25, ge=0.0, description="A race whose top is this much higher than a lying one's is someone else beside the body ...")
    rival_radius_m: float = Field(0.3, ge=0.0, description="... whose feet and legs take the cells this close to them.")
    merge_below_m: float = Field(0.1, ge=0.0, description="A race inside the cells of a lying race's body whose top is less than rival_above_m over the body's and less than this under it is on that body: the two merge at once (the older stays). One lower than this is someone else (on the floor beside a body on a sofa or a bed) and is never merged into it.")
    hold_s: float = Field(1.0, ge=0.0, description="A body the probe misses is held where it was found for this long (the race still, low) ...")
    hold_rise_m: float = Field(0.1, ge=0.0, description="... unless its top has risen this much since (getting up).")
    same_body_m: float = Field(0.25, ge=0.0, description="Two lying races whose torso points are this close have found one body: they merge at once ...")
    same_box: float = Field(0.7, gt=0.0, le=1.0, description="... as do two whose body boxes overlap by this share of the smaller one.")

    # ------------------------------------------------------------------ lying down: which end is the head
    head_keep_m: float = Field(0.4, gt=0.0, description="The head end stays where it was when an end of the body is this close to it ...")
    head_short_m: float = Field(0.2, ge=0.0, description="... and is kept when the cells end this much short of it (the head's end missed), not moved in.")
    feet_margin_m: float = Field(0.5, ge=0.0, description="The feet are at the end nearer where the person stood, when nearer by this much ...")
    topple_s: float = Field(2.5, ge=0.0, description="... if the body is found this soon after they stood (a fall; lying down on a bed takes longer) ...")
    feet_near_m: float = Field(0.6, ge=0.0, description="... and this near (feet stay put in a fall; someone who tripped while walking last stood elsewhere).")
    profile_bin_m: float = Field(0.1, gt=0.0, description="Otherwise the head is the end nearer the bulk of the body: bins of the profile along it.")
    guess_flip_frames: int = Field(15, ge=1, description="Frames the profile must disagree with its earlier choice before it changes its mind.")
