"""Which races keep outline ghosts out of their box (CaptureCore: ``settled``).

A race that walked does only while nothing says it is on a ghost (``seen_share``): a race left on
the ghost of someone who went shows the room there, and the background holds their colours.
"""
import numpy as np
import pytest

from capture.scenes import Person, Room, box_of, shirt_boxes
from services.capture.background import PaperBackground
from services.capture.core import CaptureCore
from services.common.config.capture import CaptureParams
from services.common.schema import ColourModel

FPS = 15.0


def walked(race: int, person: Person, box: tuple[int, int, int, int]) -> ColourModel:
    """A race that walked somewhere, of ``person``'s colours, whose person box is ``box``."""
    return ColourModel(race, shirt_boxes(person), {"cam": box}, {"cam": box}, still=False, travelled=True)


@pytest.mark.parametrize("seen_share", [0.1, 0.0])
def test_a_race_left_on_the_ghost_of_someone_who_went_does_not_keep_it(seen_share):
    """She stands still from the first frame through the bootstrap (the background holds her), then
    walks off; her race follows her, and a second race of her colours that walked stays on her ghost
    (born beside her as she went, it slid back onto it).  Its box shows none of her colours, and the
    background there holds them: it keeps no outline ghost out, and the ghost heals within 2 s.  With
    ``seen_share`` 0 every walked race's box does, and the ghost stays under it."""
    room = Room()
    her = Person(x=100, y=215)
    core = CaptureCore(CaptureParams(bootstrap_s=2.0, seen_share=seen_share), "cam", (320, 240), fps=FPS)
    ghost_px = room.render([her])[1] > 0
    ghost_box = box_of(ghost_px)
    leave = int(4 * FPS)
    cover = {}
    for i in range(leave + int(4 * FPS)):
        walker = Person(x=100 + 3 * max(0, i - leave), y=215)  # off to the right, still in view at the end
        img, labels = room.render([walker])
        models = [walked(1, her, box_of(labels > 0)), walked(2, her, ghost_box)] if i > leave + 3 else None
        m = core.process(img, i / FPS, i, models)
        cover[i] = (m.motion & ghost_px & (labels == 0)).mean() / ghost_px.mean()
    assert cover[leave + 8] > 0.3  # she went: her ghost shows
    late = max(cover[i] for i in range(leave + int(2 * FPS), leave + int(4 * FPS)))
    assert (late < 0.02) if seen_share > 0 else (late > 0.3), late


def _on_the_sofa(seed: int, shirt: tuple[int, int, int]):
    """G, in ``shirt``, lies on the sofa of a room of ``seed`` through start-up and leaves at ``leave``; P, in a
    shirt of the sofa's colour, will stand still before it: the room, the sofa's colour, G, P, a capture core,
    G's ghost's pixels and box, and ``leave``."""
    room = Room(seed=seed)
    sofa = (70, 90, 120)  # scenes.Room's sofa
    g = Person(x=28, y=198, shirt=shirt, lying=(76, 20))
    core = CaptureCore(CaptureParams(bootstrap_s=2.0), "cam", (320, 240), fps=FPS)
    ghost_px = room.render([g])[1] > 0
    return room, sofa, g, Person(x=180, y=215, shirt=sofa), core, ghost_px, box_of(ghost_px), int(4 * FPS)


class Recording(PaperBackground):
    """The paper's background, noting where capture said the people who walked are (``settled``)."""

    settled = None

    def apply(self, image, t, protect=None, tracked=None, settled=None, colours=None, walkers=None):
        self.settled = settled
        return super().apply(image, t, protect, tracked, settled, colours, walkers)


@pytest.mark.parametrize("case", ["her colours", "someone else's", "a shirt of the sofa's colour", "the sofa's colours",
                                  "not learned yet", "a greyscale camera", "an ROI over her legs only"])
def test_a_race_on_someone_standing_still_keeps_its_box(case):
    """She walks in after the bootstrap and stands still before the sofa; a race that walked is on her.
    Whatever its colours, nothing says it is on a ghost, and it keeps outline ghosts out of its box: her
    colours show on her; colours she does not wear are not in the background either; a shirt the colour
    of the sofa is not in the motion mask, but the sofa around her shows it (the room's colours, no sign
    of a ghost); a race whose colours are not learned yet, or on a greyscale camera, is given the benefit
    of the doubt; and an ROI over part of her box (colour_scope "roi": the colour mask is made only
    there) is judged only there."""
    room = Room()
    sofa = (70, 90, 120)  # scenes.Room's sofa
    her = Person(x=100, y=215, shirt=sofa if case == "a shirt of the sofa's colour" else (200, 60, 40))
    params = CaptureParams(bootstrap_s=2.0)
    det = Recording(params)
    core = CaptureCore(params, "cam", (320, 240), fps=FPS, colour=case != "a greyscale camera", detector=det)
    her_px = room.render([her])[1] > 0
    box = box_of(her_px)
    model = {"her colours": walked(1, her, box), "a shirt of the sofa's colour": walked(1, her, box),
             "someone else's": walked(1, Person(0, 0, shirt=(40, 200, 60)), box),
             "the sofa's colours": walked(1, Person(0, 0, shirt=sofa), box),
             "not learned yet": ColourModel(1, [], {}, {"cam": box}, still=False, travelled=True),
             "a greyscale camera": walked(1, her, box),
             "an ROI over her legs only": ColourModel(1, shirt_boxes(her), {"cam": (box[0], (box[1] + box[3]) // 2, box[2], box[3])},
                                                      {"cam": box}, still=False, travelled=True)}[case]
    arrive = int(3 * FPS)
    for i in range(arrive + int(3 * FPS)):
        people = [Person(x=100 - 6 * max(0, arrive - i), y=215, shirt=her.shirt)] if i >= arrive - 10 else []
        img, _ = room.render(people)
        m = core.process(img, i / FPS, i, [model] if i >= arrive else None)
    assert (m.motion & her_px).mean() / her_px.mean() > 0.5  # she is seen, standing still
    assert det.settled is not None and bool(det.settled[her_px].all())


def test_colour_ghosts_heal_without_protect_tracked():
    """With protect_tracked off (no race's pixels kept out of the updates), the colours of the people who
    went still tell their ghosts: she sat through start-up and walked off, her race follows her, and the
    ghost where she sat heals within 2 s by her colours (outline ghosts off, to tell them apart)."""
    room = Room()
    her = Person(x=100, y=215)
    core = CaptureCore(CaptureParams(bootstrap_s=2.0, protect_tracked=False, ghost_edge_ratio=0.0), "cam", (320, 240), fps=FPS)
    ghost_px = room.render([her])[1] > 0
    leave = int(4 * FPS)
    cover = {}
    for i in range(leave + int(4 * FPS)):
        img, labels = room.render([Person(x=100 + 3 * max(0, i - leave), y=215)])
        models = [walked(1, her, box_of(labels > 0))] if i > leave + 3 else None
        m = core.process(img, i / FPS, i, models)
        cover[i] = (m.motion & ghost_px & (labels == 0)).mean() / ghost_px.mean()
    assert cover[leave + 8] > 0.3  # she went: her ghost shows
    assert max(cover[i] for i in range(leave + int(2 * FPS), leave + int(4 * FPS))) < 0.02


@pytest.mark.parametrize("box", ["P and the ghost", "P only"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_someone_who_falls_beside_a_ghost_of_their_colours_stays_seen(seed, box):
    """G stands through start-up (the background holds them) and walks off; P, in the same blue top,
    has walked in and falls beside where G stood, just as G goes, and lies still touching G's ghost:
    one still blob.  Where P's race box covers P and the ghost, P's colours are on under a tenth of
    the motion there: the box as a whole looks like a race on a ghost, but the blob that shows P's
    colours is kept out of outline ghosts.  Where it covers P only, the blob is under half inside it,
    and the background holds G's colours on it more than the frame shows them, as for a colour ghost;
    but P's colours show on it inside P's box, and it is not one.  P stays in the mask either way (the
    fall alarm needs them tracked)."""
    room = Room(seed=seed)
    g = Person(x=100, y=215)
    trousers = (150, 160, 165)  # light grey
    core = CaptureCore(CaptureParams(bootstrap_s=2.0), "cam", (320, 240), fps=FPS)
    ghost_px = room.render([g])[1] > 0
    arrive, leave = int(4 * FPS), int(8 * FPS)
    fall = leave  # as G goes
    cover = {}
    for i in range(fall + int(5 * FPS)):
        people = [Person(x=100 - 6 * max(0, i - leave), y=215)] if i < leave + 25 else []  # G, off to the left
        if i >= arrive:  # P: in from the right, stops beside G, falls and lies touching where G stood
            people.append(Person(x=max(140, 330 - 6 * (i - arrive)), y=215, trousers=trousers) if i < fall
                          else Person(x=113, y=215, trousers=trousers, lying=(56, 18)))
        img, labels = room.render(people)
        g_px = labels == 1 if i < leave + 25 else np.zeros_like(ghost_px)
        p_px = labels == len(people)
        models = []
        if i >= leave and g_px.any():
            models.append(walked(1, g, box_of(g_px)))
        if i >= arrive + 5 and p_px.any():
            models.append(walked(2, g, box_of(p_px | ghost_px if box == "P and the ghost" else p_px)))  # G's colours: the same top
        m = core.process(img, i / FPS, i, models or None)
        if i >= fall:
            cover[i] = (m.motion & p_px).sum() / p_px.sum()
    assert min(cover[fall + int(s * FPS)] for s in (0.5, 1, 1.5, 2, 3, 4.9)) > 0.9, cover


@pytest.mark.parametrize("shirt", [(200, 60, 40), (40, 50, 190)])  # blue, red
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_race_that_learnt_the_room_on_a_ghost_does_not_keep_it(seed, shirt):
    """G lies on the sofa through start-up (the background holds them), gets up and walks off, their race
    following them; a second race that walked is left on their ghost, with the sofa's colours (learnt
    there: the ghost's motion pixels show the sofa).  Those colours are on the ghost in the frame, and on
    the sofa around it: the room's, no sign of anyone.  The background holds G's colours there and the
    frame does not: capture names the race that alone keeps it from being G's ghost with the room's colours
    (``room_colours``; the tracker drops that model and its walk, where the race walked only along the
    ghost); then it heals by G's colours and the rest of it (G's legs, not of G's shirt) as outline
    ghosts do: nothing is left 2 s after G went.  P, in a shirt of the sofa's
    colour, walked in and stands still before the sofa: P stays in the mask and is not named."""
    room, sofa, g, p_at, core, ghost_px, ghost_box, leave = _on_the_sofa(seed, shirt)
    cover, named, p_cover = {}, set(), {}
    for i in range(leave + int(4 * FPS)):
        people = [Person(x=180, y=215, shirt=sofa) if i >= leave - 30 else Person(x=330 - 5 * i, y=215, shirt=sofa)]
        if i < leave:
            people.append(g)
        else:  # up and off to the right
            people.append(Person(x=min(300, 70 + 8 * (i - leave)), y=215, shirt=shirt))
        img, labels = room.render(people)
        models = None
        if i > leave + 3:  # once named, the tracker drops that race's model and its walk (TrackerCore._learn_colour)
            on_ghost = (ColourModel(2, [], {}, {"cam": ghost_box}, still=True, travelled=False) if named else
                        ColourModel(2, shirt_boxes(Person(0, 0, shirt=sofa)), {"cam": ghost_box}, {"cam": ghost_box},
                                    still=False, travelled=True))
            models = [walked(1, people[1], box_of(labels == 2)), walked(3, p_at, box_of(labels == 1)), on_ghost]
        m = core.process(img, i / FPS, i, models)
        named |= set(m.room_colours)
        cover[i] = (m.motion & ghost_px & (labels == 0)).mean() / ghost_px.mean()
        p_cover[i] = (m.motion & (labels == 1)).sum() / max(1, (labels == 1).sum())
    assert cover[leave + 8] > 0.3  # G went: their ghost shows
    assert max(cover[i] for i in range(leave + int(2 * FPS), leave + int(4 * FPS))) < 0.02
    assert named == {2}
    before = p_cover[leave - 1]  # P, standing still, before anything heals
    assert before > 0.8 and min(p_cover[i] for i in range(leave + 20, leave + int(4 * FPS))) > before - 0.02  # (G passed in front of P)


@pytest.mark.parametrize("shirt", [(70, 90, 120), (100, 115, 125)])  # the sofa's colour, the grey floor's
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_someone_of_the_rooms_colours_who_falls_against_a_ghost_stays_seen(seed, shirt):
    """G lies on the sofa through start-up; P, in a shirt of the room's colours, has walked in and falls,
    lying on the floor in front of the sofa against G's ghost (one still blob), and G then gets up and
    goes.  P's colours are the room's around the blob, as those of a race that learnt the sofa on a
    ghost are; but inside P's box the blob is P, not G's ghost (the background holds G's colours on
    little of it): P keeps the blob, stays in the mask and is not named in ``room_colours`` (nor would
    capture heal it if P were: a naming is the tracker's to judge, by where P walked)."""
    room = Room(seed=seed)
    g = Person(x=28, y=198, lying=(76, 20))
    core = CaptureCore(CaptureParams(bootstrap_s=2.0), "cam", (320, 240), fps=FPS)
    arrive, fall, leave = int(3 * FPS), int(5 * FPS), int(7 * FPS)
    named, cover = set(), {}
    for i in range(leave + int(5 * FPS)):
        people = [g if i < leave else Person(x=min(300, 70 + 8 * (i - leave)), y=215)]  # G, up and off to the right
        if i >= arrive:
            people.append(Person(x=max(40, 330 - 10 * (i - arrive)), y=215, shirt=shirt) if i < fall else
                          Person(x=30, y=217, shirt=shirt, lying=(70, 18)))
        img, labels = room.render(people)
        g_px, p_px = labels == 1, labels == 2
        models = []
        if i > leave + 3:
            models.append(walked(1, people[0], box_of(g_px)))
        if i >= arrive + 5 and p_px.any():
            models.append(walked(2, people[1], box_of(p_px)))
        m = core.process(img, i / FPS, i, models or None)
        named |= set(m.room_colours)
        if i >= fall + 15:
            cover[i] = (m.motion & p_px).sum() / p_px.sum()
    assert not named
    before = cover[leave - 1]  # lying still, before G goes
    assert before > 0.5 and min(cover[i] for i in range(leave, leave + int(5 * FPS))) >= before - 0.02, cover


@pytest.mark.parametrize("shirt", [(200, 60, 40), (40, 50, 190)])  # blue, red
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_race_that_walked_along_a_ghost_with_the_rooms_colours_is_named_by_its_outline(seed, shirt):
    """G lies on the sofa through start-up and gets up and goes; their own race has no colours yet (its first
    model was dropped: colour ghosts cannot tell G's ghost).  A race that walked (sliding along the ghost as it
    appeared) is on the ghost with the sofa's colours.  The ghost's outline is an edge of the background, not
    of the frame: an outline ghost, kept only by that race's box, where nothing tells the race from the room:
    capture names it (``room_colours``, by the outline) and heals nothing for it; once the tracker has dropped
    its walk (emulated: its model turns still, two frames later, as the tracker's answer comes back), the ghost
    is looked for again at once and heals on the next frame, not at the next periodic check.  P, in a shirt of
    the sofa's colour, walked in and stands still before the sofa, and is not named."""
    room, sofa, g, p_at, core, ghost_px, ghost_box, leave = _on_the_sofa(seed, shirt)
    cover, named_at, answered = {}, None, None
    for i in range(leave + int(4 * FPS)):
        people = [p_at if i >= leave - 30 else Person(x=330 - 5 * i, y=215, shirt=sofa)]
        people.append(g if i < leave else Person(x=min(300, 70 + 8 * (i - leave)), y=215, shirt=shirt))
        img, labels = room.render(people)
        models = None
        if i > leave + 3:
            dropped = answered is not None and i >= answered
            on_ghost = ColourModel(2, [] if dropped else shirt_boxes(Person(0, 0, shirt=sofa)), {"cam": ghost_box}, {"cam": ghost_box},
                                   still=dropped, travelled=False)
            models = [ColourModel(1, [], {}, {"cam": box_of(labels == 2)}, still=False, travelled=True),
                      walked(3, p_at, box_of(labels == 1)), on_ghost]
        m = core.process(img, i / FPS, i, models)
        if m.room_colours and named_at is None:
            assert m.room_colours == [2]
            named_at, answered = i, i + 2
        cover[i] = (m.motion & ghost_px & (labels == 0)).mean() / ghost_px.mean()
    assert cover[leave + 8] > 0.3  # G went: their ghost shows
    assert named_at is not None and named_at <= leave + int(2 * FPS)
    assert cover[named_at] > 0.1  # nothing healed for the named race
    assert max(cover[i] for i in range(answered + 1, leave + int(4 * FPS))) < 0.02, (named_at, cover)


def _widened(box: tuple[int, int, int, int], by: int) -> tuple[int, int, int, int]:
    return box[0] - by, box[1] - by, box[2] + by, box[3] + by


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_ghost_claimed_by_a_race_that_has_not_walked_heals_in_the_box_of_a_walker_no_colours_judge(seed):
    """T stands through start-up (the background holds them) and walks off, their race following them, its
    colours not learnt yet (so colour ghosts cannot tell T's ghost: outline ghosts must).  A race that has not
    walked (born on T's ghost) is on the ghost, and the box of a race that walked and went somewhere covers the
    ghost too: someone nearer the camera on the same line of sight, or a race that walked off T and stopped
    there.  Its colours cannot say whether it is on a person (none learnt yet), and two races claim the ghost's
    pixels (the one on the ghost has no colours either: confirmed, its colours rejected as the room's): the
    walker's box keeps no outline ghost there, and the ghost heals within 2 s."""
    room = Room(seed=seed)
    t_at = Person(x=100, y=215)
    core = CaptureCore(CaptureParams(bootstrap_s=2.0), "cam", (320, 240), fps=FPS)
    ghost_px = room.render([t_at])[1] > 0
    ghost_box = box_of(ghost_px)
    leave = int(4 * FPS)
    cover = {}
    for i in range(leave + int(4 * FPS)):
        img, labels = room.render([Person(x=100 + 3 * max(0, i - leave), y=215)])
        models = None
        if i > leave + 3:
            across = _widened(ghost_box, 12)
            walker = ColourModel(2, [], {}, {"cam": across}, still=False, travelled=True)
            follows = ColourModel(1, [], {}, {"cam": box_of(labels > 0)}, still=False, travelled=True)
            models = [follows, walker, ColourModel(3, [], {}, {"cam": ghost_box}, still=True)]
        m = core.process(img, i / FPS, i, models)
        cover[i] = (m.motion & ghost_px & (labels == 0)).mean() / ghost_px.mean()
    assert cover[leave + 8] > 0.3  # T went: their ghost shows
    assert max(cover[i] for i in range(leave + int(2 * FPS), leave + int(4 * FPS))) < 0.02, cover


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_someone_standing_still_whose_colours_show_keeps_their_box_where_a_race_that_has_not_walked_is(seed):
    """P walked in and stands still; their race (P's colours, which show on P: nothing says it is on a ghost) is
    on them, and a race that has not walked was born on P's legs.  P's race keeps its whole box, where the other
    race is too: P stays in the mask."""
    room = Room(seed=seed)
    her = Person(x=100, y=215, shirt=(200, 60, 40))
    params = CaptureParams(bootstrap_s=2.0)
    det = Recording(params)
    core = CaptureCore(params, "cam", (320, 240), fps=FPS, detector=det)
    her_px = room.render([her])[1] > 0
    box = box_of(her_px)
    legs = (box[0], (box[1] + box[3]) // 2, box[2], box[3])
    arrive = int(3 * FPS)
    for i in range(arrive + int(3 * FPS)):
        people = [Person(x=100 - 6 * max(0, arrive - i), y=215, shirt=her.shirt)] if i >= arrive - 10 else []
        img, _ = room.render(people)
        models = [walked(1, her, box), ColourModel(2, [], {}, {"cam": legs}, still=True)] if i >= arrive else None
        m = core.process(img, i / FPS, i, models)
    assert (m.motion & her_px).mean() / her_px.mean() > 0.5
    assert det.settled is not None and bool(det.settled[her_px].all())


RUG = (60, 70, 160)  # a striped rug's stripes, and the clothes of the one who falls on it


def _rug_room(seed: int) -> Room:
    room = Room(seed=seed)
    for x in range(60, 230, 8):  # vertical stripes 4 px wide: a textured floor, whose edges outline a blob of its colour
        room.background[205:238, x:x + 4] = RUG
        room.background[205:238, x + 4:x + 8] = (150, 150, 150)
    return room


@pytest.mark.parametrize("case", ["lying, no colours yet", "a greyscale camera"])
@pytest.mark.parametrize("seed", [0, 1])
def test_someone_lying_on_a_rug_of_their_colours_stays_seen_where_a_race_that_has_not_walked_is_too(seed, case):
    """P, dressed in the colours of a striped rug, walks in and lies still on it; P's race (no colours learnt yet:
    they are the rug's) is on them, lying, and a race that has not walked, with no colours either, is over them
    too.  P's blob ends inside them where their clothes match the stripes, and its outline is then more an edge
    of the rug than of the frame: only P's box keeps it from healing as an outline ghost.  It does, lying (or on
    a greyscale camera, where no race is judged by its colours): P keeps as much of the mask as with no other
    race there."""
    def cover(claimed: bool) -> float:
        room = _rug_room(seed)
        her = Person(x=100, y=230, shirt=RUG, trousers=RUG, lying=(90, 20))
        core = CaptureCore(CaptureParams(bootstrap_s=2.0), "cam", (320, 240), fps=FPS, colour=case != "a greyscale camera")
        her_px = room.render([her])[1] > 0
        box = box_of(her_px)
        arrive = int(3 * FPS)
        seen = []
        for i in range(arrive + int(5 * FPS)):
            people = [her] if i >= arrive else [Person(x=100 - 6 * (arrive - i), y=215, shirt=RUG, trousers=RUG)] if i >= arrive - 10 else []
            img, _ = room.render(people)
            models = None
            if i >= arrive:
                models = [ColourModel(1, [], {}, {"cam": box}, still=False, travelled=True, lying=case != "a greyscale camera")]
                if claimed:
                    models.append(ColourModel(2, [], {}, {"cam": box}, still=True))
            m = core.process(img, i / FPS, i, models)
            if i >= arrive + 15:
                seen.append((m.motion & her_px).mean() / her_px.mean())
        return min(seen)

    alone = cover(False)
    assert alone > 0.3
    assert cover(True) >= alone - 0.02
