"""The map editor's logic without a window: map operations, picking, undo/redo, gestures and keys."""
from __future__ import annotations

import pytest

from uavsim.app.editor import model as M
from uavsim.app.editor.edits import Editor

CTRL, SHIFT = frozenset({"ctrl"}), frozenset({"shift"})


def three() -> M.MapState:
    return M.MapState(300, 300, ((50, 50, 10), (150, 150, 20.0), (250, 60, 15)))


# ---------------------------------------------------------------------------- operations
def test_operations_return_new_states_and_keep_untouched_numbers():
    s = three()
    added = M.add_circle(s, 100.4, 200.6, 12.2, step=1)
    assert added.obstacles[-1] == (100, 201, 12) and all(isinstance(v, int) for v in added.obstacles[-1])
    assert s.obstacles == three().obstacles  # the original is unchanged
    moved = M.move_circle(s, 1, 160.26, 140, step=0.5)
    assert moved.obstacles[1] == (160.5, 140, 20.0) and isinstance(moved.obstacles[1][2], float)  # radius untouched
    assert M.move_circle(s, 1, 150, 150).obstacles[1] == (150, 150, 20.0)  # no change: 20.0 stays 20.0
    assert isinstance(M.move_circle(s, 1, 150, 150).obstacles[1][2], float)
    assert M.resize_circle(s, 0, 3.7, step=0).obstacles[0] == (50, 50, 3.7)
    assert M.resize_circle(s, 0, -5, step=1).obstacles[0][2] == 1  # never below one snap step
    assert M.resize_circle(s, 0, 0.01, step=0).obstacles[0][2] == 0.5
    assert M.delete_circle(s, 0).obstacles == ((150, 150, 20.0), (250, 60, 15))
    assert M.set_arena(s, 400, 5).width == 400 and M.set_arena(s, 400, 5).height == M.MIN_ARENA


def test_tidy_writes_whole_numbers_as_ints_and_drops_float_noise():
    assert M.tidy(80.0) == 80 and isinstance(M.tidy(80.0), int)
    assert M.tidy(0.1 + 0.2) == 0.3
    assert M.tidy(12.26, 0.5) == 12.5 and M.tidy(-0.2, 1) == 0 and str(M.tidy(-0.2, 1)) == "0"


def test_same_treats_ints_and_floats_alike():
    assert M.same(M.MapState(300, 300, ((1, 2, 3),)), M.MapState(300.0, 300.0, ((1.0, 2.0, 3.0),)))
    assert not M.same(three(), M.delete_circle(three(), 2))


def test_hit_test_rim_body_and_topmost():
    s = M.MapState(300, 300, ((100, 100, 20), (115, 100, 10)))
    assert M.hit_test(s, 100, 100, tolerance=2) == (0, "body")
    assert M.hit_test(s, 81, 100, tolerance=2) == (0, "rim")  # 19 from the centre of radius 20
    assert M.hit_test(s, 78.5, 100, tolerance=2) == (0, "rim")  # just outside the edge
    assert M.hit_test(s, 75, 100, tolerance=2) is None
    assert M.hit_test(s, 115, 100, tolerance=2) == (1, "body")  # the later circle is on top
    tiny = M.MapState(300, 300, ((50, 50, 1),))
    assert M.hit_test(tiny, 50, 50, tolerance=3) == (0, "body")  # a small circle keeps a body


def test_overlaps_and_outside():
    s = M.MapState(100, 100, ((20, 20, 10), (40, 20, 10), (55, 20, 10), (95, 50, 6), (50, 3, 3), (50, 50, 5)))
    pairs = M.overlaps(s)
    assert [(i, j) for i, j, _ in pairs] == [(1, 2)]  # 0 and 1 only touch (d = 20 = r0 + r1)
    assert pairs[0][2] == pytest.approx(5.0)
    assert M.outside(s) == [3]  # x + r = 101 > 100; (50, 3, 3) touches the bottom wall, still inside
    assert M.outside(M.set_arena(s, 200, 200)) == []


def test_history_undo_redo_and_a_new_edit_drops_the_redo():
    a = three()
    b = M.delete_circle(a, 0)
    c = M.delete_circle(b, 0)
    h = M.History(a)
    assert not h.push(M.MapState(300.0, 300.0, a.obstacles))  # equal: nothing to undo
    assert h.push(b) and h.push(c) and h.current == c
    assert h.undo() and h.current == b and h.undo() and h.current == a and not h.undo()
    assert h.redo() and h.current == b
    d = M.add_circle(b, 1, 1, 1)
    h.push(d)
    assert not h.can_redo and h.current == d
    assert h.undo() and h.current == b


# ---------------------------------------------------------------------------- gestures and keys
def test_click_adds_drag_moves_rim_resizes_each_one_undo_step():
    ed = Editor(three(), snap=1, new_radius=8)
    ed.press(100, 250, 1, tolerance=2)
    ed.release(100, 250, 1)
    assert ed.state.obstacles[-1] == (100, 250, 8) and ed.selected == 3
    # drag the body: the grab offset is kept (grabbed 3 right of the centre)
    ed.press(153, 150, 1, tolerance=2)
    for x in (160, 170, 183):
        ed.motion(x, 140)
    assert ed.dragging and ed.state.obstacles[1] == (180, 140, 20.0)
    ed.release(183, 140, 1)
    assert ed.history.current.obstacles[1] == (180, 140, 20.0) and not ed.dragging
    # drag the rim outwards by 5
    ed.press(180 + 20, 140, 1, tolerance=2)
    ed.motion(180 + 25, 140)
    ed.release(180 + 25, 140, 1)
    assert ed.state.obstacles[1] == (180, 140, 25)
    ed.key("z", CTRL)
    assert ed.state.obstacles[1] == (180, 140, 20.0)
    ed.key("z", CTRL)
    assert ed.state.obstacles[1] == (150, 150, 20.0)
    ed.key("z", CTRL)
    assert ed.state == three()
    ed.key("y", CTRL)  # redo the add
    assert len(ed.state.obstacles) == 4 and ed.state.obstacles[1] == (150, 150, 20.0)
    ed.key("z", CTRL | SHIFT)  # redo the move
    assert ed.state.obstacles[1] == (180, 140, 20.0)


def test_a_press_without_moving_selects_and_changes_nothing():
    ed = Editor(three())
    ed.press(50, 50, 1, tolerance=2)
    ed.release(50, 50, 1)
    assert ed.selected == 0 and not ed.history.can_undo and ed.state == three()


def test_wheel_right_click_delete_key_nudge_and_arena_keys():
    ed = Editor(three(), snap=1)
    ed.wheel(3, 250, 60, tolerance=2)
    assert ed.state.obstacles[2] == (250, 60, 18) and ed.selected == 2
    ed.wheel(-1, 10, 290, tolerance=2, fast=True)  # not over a circle: the selected one, 5 steps
    assert ed.state.obstacles[2][2] == 13
    ed.key("right", frozenset())
    ed.key("up", SHIFT)
    assert ed.state.obstacles[2][:2] == (251, 70)
    ed.key("delete", frozenset())
    assert len(ed.state.obstacles) == 2 and ed.selected is None
    ed.press(50, 50, 3, tolerance=2)  # right click deletes the circle under the pointer
    assert ed.state.obstacles == ((150, 150, 20.0),)
    for key in ("]", "]", "-"):
        assert ed.key(key, frozenset())
    assert (ed.state.width, ed.state.height) == (320, 290)
    assert not ed.key("x", frozenset())  # not an editing key
    for _ in range(10):  # nine edits, then one too many
        ed.key("z", CTRL)
    assert ed.state == three() and ed.note == "nothing to undo"


def test_click_outside_the_arena_adds_nothing_and_says_why():
    ed = Editor(three())
    ed.press(-5, 100, 1, tolerance=1)
    assert ed.state == three() and "inside the arena" in ed.note


def test_selection_is_dropped_when_undo_removes_the_circle():
    ed = Editor(M.MapState())
    ed.press(100, 100, 1)
    assert ed.selected == 0
    ed.undo()
    assert ed.selected is None and ed.state.obstacles == ()


def test_bad_editor_settings():
    with pytest.raises(ValueError, match="--snap"):
        Editor(M.MapState(), snap=-1)
    with pytest.raises(ValueError, match="--radius"):
        Editor(M.MapState(), new_radius=0)
