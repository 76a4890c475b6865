"""sim:// cameras on the wall clock (``epoch=``): the captures of a compose site start seconds apart,
in separate containers, and must still film one world."""
import time

import pytest

from services.sim.source import SimSource

FPS = 15.0  # fall-forward's frame rate


def read_now(src: SimSource, epoch: float, period: float = 85.0) -> None:
    """Read a frame; its scenario time must be the world's time during the read (modulo the loop)."""
    before = time.time() - epoch
    src.read()
    after = time.time() - epoch
    assert before % period - 1.0 / FPS - 1e-6 <= src.t <= after % period + 1e-6, (before, src.t, after)


def test_sources_opened_apart_with_one_epoch_show_the_moment_of_the_world():
    epoch = time.time() - 3.0
    a = SimSource(f"sim://fall-forward?epoch={epoch}#cam1")
    read_now(a, epoch)
    time.sleep(0.5)
    b = SimSource(f"sim://fall-forward?epoch={epoch}#cam2")  # opened later, as a container started later
    read_now(b, epoch)
    read_now(a, epoch)
    assert b.t >= 3.5 - 1.0 / FPS  # the frame of the moment: frames are 1/FPS apart (read_now's bound)


def test_a_slow_reader_skips_frames_instead_of_falling_behind_the_world():
    epoch = time.time()
    src = SimSource(f"sim://fall-forward?epoch={epoch}#cam1")
    read_now(src, epoch)
    time.sleep(1.0)  # a capture busy for a second: a live camera went on
    read_now(src, epoch)
    assert src.t >= 1.0 - 1.0 / FPS


def test_a_looping_source_on_the_wall_clock_wraps_at_the_scenario_end():
    epoch = time.time() - 85.0 - 2.0  # fall-forward lasts 85 s
    src = SimSource(f"sim://fall-forward?loop=1&epoch={epoch}#cam1")
    read_now(src, epoch)
    assert src.t < 5.0


def test_without_loop_the_source_ends_with_the_scenario():
    src = SimSource(f"sim://fall-forward?epoch={time.time() - 90.0}#cam1")
    assert src.read() is None


def test_before_the_epoch_the_camera_waits_for_it():
    epoch = time.time() + 0.5
    src = SimSource(f"sim://fall-forward?epoch={epoch}#cam1")
    src.read()
    assert time.time() >= epoch - 0.01 and src.t == 0.0


def test_a_bad_epoch_is_named():
    with pytest.raises(ValueError, match="epoch=.*expected a number"):
        SimSource("sim://fall-forward?epoch=soon#cam1")
