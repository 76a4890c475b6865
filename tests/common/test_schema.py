import numpy as np
import pytest

from services.common.messages import DecodeError, decode, encode
from services.common.schema import (HIST_LEN, AlarmEvent, CameraState, ColourModel, ColourModels, MaskFrame, Masks, Track,
                                    Tracks, pack_masks, unpack_masks)


def test_mask_frame_survives_the_wire():
    rng = np.random.default_rng(0)
    motion = np.zeros((240, 320), bool)
    motion[100:180, 150:190] = True
    hist = np.zeros((6, 8, HIST_LEN), np.uint16)
    hist[3, 4] = rng.integers(0, 500, HIST_LEN)
    colour = {7: motion & (rng.random(motion.shape) > 0.5), 9: ~motion}
    frame = MaskFrame("cam1", 12.5, 42, motion, hist, colour, {7: np.arange(HIST_LEN, dtype=float), 9: np.ones(HIST_LEN)})
    msg = decode(encode(Masks.from_frame(frame, room="living", src="capture/cam1")), Masks)
    back = msg.to_frame()
    assert back.camera == "cam1" and back.seq == 42 and back.t == pytest.approx(12.5)
    assert np.array_equal(back.motion, motion)
    assert np.array_equal(back.cell_hist, hist)
    assert set(back.colour) == {7, 9} and all(np.array_equal(back.colour[r], colour[r]) for r in colour)
    np.testing.assert_array_equal(back.race_hist[7], np.arange(HIST_LEN))


def test_masks_are_small_on_the_wire():
    motion = np.zeros((240, 320), bool)
    motion[90:200, 140:175] = True
    frame = MaskFrame("cam1", 0.0, 1, motion, np.zeros((6, 8, HIST_LEN), np.uint16))
    assert len(encode(Masks.from_frame(frame, room="r"))) < 700


def test_unpack_rejects_a_mask_of_the_wrong_size():
    blob = pack_masks(np.ones((10, 10), bool))
    with pytest.raises(DecodeError, match="expected 400"):
        unpack_masks(blob, (20, 20))
    with pytest.raises(DecodeError, match="not zlib"):
        unpack_masks(b"garbage", (2, 2))


def test_track_and_alarm_messages_validate_content():
    t = Track(3, 1.0, 2.0, 0.1, cameras=["cam1"])
    msg = decode(encode(Tracks(room="living", tracks=[t.to_dict()])), Tracks)
    assert msg.track_list() == [t]
    with pytest.raises(DecodeError, match="finite number"):
        decode(encode(Tracks(room="r", tracks=[{"id": 1, "x": "a", "y": 0, "z": 0}])))
    merged = Track(4, 1.1, 2.0, 0.1, merged_into=3)
    msg = decode(encode(Tracks(room="living", tracks=[t.to_dict()], lost=[merged.to_dict()])), Tracks)
    assert msg.lost_list() == [merged] and "merged_into" not in t.to_dict()  # only lost tracks that merged carry it
    with pytest.raises(DecodeError, match="state 'weird'"):
        decode(encode(AlarmEvent(alarm_id="a1", state="weird")))
    with pytest.raises(DecodeError, match="state 'sleepy'"):
        decode(encode(CameraState(state="sleepy")))
    models = decode(encode(ColourModels(room="r", races=[ColourModel(1, [(0, 10, 50, 255, 50, 255)], {"cam1": (1, 2, 3, 4)}).to_dict()])))
    assert models.models()[0].roi == {"cam1": (1, 2, 3, 4)}
    where_only = ColourModel(2, [], {}, {"cam1": (10, 20, 30, 90)})  # a tracked person, colour not learned yet
    assert decode(encode(ColourModels(room="r", races=[where_only.to_dict()]))).models() == [where_only]
    with pytest.raises(DecodeError, match="rois 4"):
        decode(encode(ColourModels(room="r", races=[{"race": 3, "boxes": [], "person": {"cam1": [1, 2]}}])))
    still = ColourModel(5, [], {}, {"cam1": (10, 20, 30, 90)}, still=True)  # a race that has not walked (maybe on a ghost)
    assert decode(encode(ColourModels(room="r", races=[still.to_dict()]))).models() == [still]
    assert "still" not in where_only.to_dict() and not where_only.still  # a race that walked: the default
    with pytest.raises(DecodeError, match="still must be true or false, got 'yes'"):
        decode(encode(ColourModels(room="r", races=[{"race": 3, "boxes": [], "still": "yes"}])))
    went = ColourModel(6, [(0, 10, 50, 255, 50, 255)], {}, {}, travelled=True)  # walked somewhere: capture looks for its ghosts
    assert decode(encode(ColourModels(room="r", races=[went.to_dict()]))).models() == [went]
    assert "travelled" not in still.to_dict()
    with pytest.raises(DecodeError, match="travelled"):
        decode(encode(ColourModels(room="r", races=[{"race": 3, "boxes": [], "travelled": 1}])))
    lying = ColourModel(7, [], {}, {"cam1": (10, 20, 90, 60)}, lying=True)  # someone lying down: capture keeps their box
    assert decode(encode(ColourModels(room="r", races=[lying.to_dict()]))).models() == [lying]
    assert "lying" not in went.to_dict()
    with pytest.raises(DecodeError, match="lying must be true or false, got 0"):
        decode(encode(ColourModels(room="r", races=[{"race": 3, "boxes": [], "lying": 0}])))


def test_the_ghosts_capture_healed_travel_as_boxes_and_bad_boxes_are_named():
    motion = np.zeros((240, 320), bool)
    frame = MaskFrame("cam1", 1.0, 3, motion, np.zeros((6, 8, HIST_LEN), np.uint16), ghosts=[(140, 100, 170, 140)])
    back = decode(encode(Masks.from_frame(frame, room="living")), Masks).to_frame()
    assert back.ghosts == [(140, 100, 170, 140)]
    for bad in ([[140, 100, 120, 140]], [[0, 0, 321, 10]], [[1, 2, 3]]):
        msg = Masks.from_frame(frame, room="living")
        msg.ghosts = bad
        with pytest.raises(DecodeError, match=r"ghosts\[0\] must be \[x0, y0, x1, y1\]"):
            decode(encode(msg), Masks)


def test_the_races_named_with_a_healed_ghost_travel_as_numbers_and_a_repeat_is_named():
    """``room_colours``: the races whose colours were the room's on a colour ghost capture healed."""
    motion = np.zeros((240, 320), bool)
    frame = MaskFrame("cam1", 1.0, 3, motion, np.zeros((6, 8, HIST_LEN), np.uint16), ghosts=[(140, 100, 170, 140)], room_colours=[4, 9])
    assert decode(encode(Masks.from_frame(frame, room="living")), Masks).to_frame().room_colours == [4, 9]
    msg = Masks.from_frame(frame, room="living")
    msg.room_colours = [4, 4]
    with pytest.raises(DecodeError, match="listed twice in room_colours"):
        decode(encode(msg), Masks)
    msg.room_colours = [-1]
    with pytest.raises(DecodeError, match="room_colours"):
        decode(encode(msg), Masks)
