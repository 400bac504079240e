"""The quarter-car animation: frames follow the response, the player drives them in JS."""

from __future__ import annotations

import numpy as np
import pytest
from bokeh.document import Document
from bokeh.models import CustomJS, Span

from dashboard import animation
from model.road import Bump
from model.vehicle import QuarterCar


@pytest.fixture(scope="module")
def bump():
    return Bump()


@pytest.fixture(scope="module")
def response(bump):
    return QuarterCar().bump_response(bump, t_end=5.0, dt=1e-3)  # 5001 samples


def _centers(frames, part):
    return np.array([np.mean(y) for y in frames[f"{part}_y"]])


def test_body_and_wheel_move_along_xb_and_xw(response):
    # 101 frames over 0..5 s fall exactly on every 50th sample of the response
    frames = animation.animation_frames(response, 101, exaggeration=3.0)
    np.testing.assert_allclose(frames["t"], response.t[::50], atol=1e-12)
    body = _centers(frames, "body")
    wheel = _centers(frames, "wheel")
    np.testing.assert_allclose(body, animation.BODY_CENTER_REST + 3.0 * response.xb[::50],
                               atol=1e-12)
    np.testing.assert_allclose(wheel, animation.WHEEL_CENTER_REST + 3.0 * response.xw[::50],
                               atol=1e-12)
    # the body really moves: its range is three times that of x_b (tens of mm)
    assert np.ptp(body) == pytest.approx(3.0 * np.ptp(response.xb[::50]))
    assert np.ptp(response.xb) > 0.05


def test_springs_connect_the_parts(response):
    frames = animation.animation_frames(response, 51)
    for i in (0, 10, 25, 50):
        tyre, spring = frames["tyre_y"][i], frames["spring_y"][i]
        wheel, body = frames["wheel_y"][i], frames["body_y"][i]
        assert tyre[0] == pytest.approx(3.0 * frames["xr"][i])  # on the road
        assert tyre[-1] == pytest.approx(min(wheel))  # to the wheel's bottom
        assert spring[0] == pytest.approx(max(wheel))
        assert spring[-1] == pytest.approx(min(body))


def test_road_scrolls_past_the_tyre_at_the_vehicle_speed(response, bump):
    frames = animation.animation_frames(response, 101, speed=bump.speed, exaggeration=2.0)
    x = np.linspace(-animation.ROAD_HALF_WINDOW, animation.ROAD_HALF_WINDOW,
                    animation.ROAD_POINTS)
    for i in (0, 12, 20, 40):
        t = frames["t"][i]
        # the road point x metres ahead of the tyre reaches it x / V seconds later
        expected = 2.0 * bump.displacement(t + x / bump.speed)
        inside = (t + x / bump.speed >= 0) & (t + x / bump.speed <= 5.0)
        np.testing.assert_allclose(frames["road_y"][i][inside], expected[inside], atol=2e-5)


def test_packed_coordinates_hold_each_frame_at_its_offsets(response):
    frames = animation.animation_frames(response, 40)
    packed = animation.pack_coordinates(frames)
    offsets, lengths = animation.part_layout()
    stride = sum(lengths)
    assert packed.dtype == np.float32 and packed.size == 40 * stride
    # what FRAME_JS slices out for frame i and part k is that part's y in frame i
    for i in (0, 17, 39):
        for k, part in enumerate(animation.MOVING_PARTS):
            start = i * stride + offsets[k]
            np.testing.assert_allclose(packed[start:start + lengths[k]], frames[f"{part}_y"][i],
                                       rtol=1e-6, atol=1e-6)


def test_invalid_arguments_are_rejected(response):
    with pytest.raises(ValueError, match="at least 2 frames"):
        animation.animation_frames(response, 1)
    with pytest.raises(ValueError, match="speed"):
        animation.animation_frames(response, 10, speed=0.0)


def _player_callbacks(anim):
    root = anim.layout.get_root(Document())
    players = [m for m in root.select({}) if type(m).__name__ == "Player"]
    assert len(players) == 1
    return [cb for cb in players[0].js_property_callbacks.get("change:value", [])
            if isinstance(cb, CustomJS)]


def test_player_drives_the_glyphs_client_side(response):
    cursors = [Span(location=0.0, dimension="height") for _ in range(2)]
    anim = animation.build_quarter_car_animation(response, 120, cursors=cursors)
    assert anim.player.start == 0 and anim.player.end == 119
    callbacks = _player_callbacks(anim)
    frame_callbacks = [cb for cb in callbacks if "coords" in cb.args and "body" in cb.args]
    cursor_callbacks = [cb for cb in callbacks if "cursors" in cb.args]
    assert len(frame_callbacks) == 1 and len(cursor_callbacks) == 1
    assert frame_callbacks[0].args["body"] is anim.sources["body"]
    assert frame_callbacks[0].args["frames"] is anim.frames
    assert frame_callbacks[0].args["coords"] is anim.coords
    assert list(cursor_callbacks[0].args["cursors"]) == cursors
    # real-time playback: 5 s over 119 intervals
    assert anim.player.interval == round(5000 / 119)


def test_update_replaces_frames_and_keeps_the_position(response, bump):
    anim = animation.build_quarter_car_animation(response, 60)
    anim.player.value = 20
    before = list(anim.frame_data["body_y"][20])
    softer = QuarterCar(cs=12000.0).bump_response(bump, t_end=5.0, dt=1e-3)
    anim.update(softer)
    assert not np.allclose(anim.frame_data["body_y"][20], before)
    np.testing.assert_allclose(anim.sources["body"].data["y"], anim.frame_data["body_y"][20])
    np.testing.assert_allclose(anim.frames.data["xb"], np.interp(anim.frames.data["t"],
                                                                 softer.t, softer.xb))
    assert anim.time_label.text == f"t = {anim.frames.data['t'][20]:.2f} s"


def test_standalone_layout_saves_as_static_html(response, tmp_path):
    layout = animation.quarter_car_animation(response, 30)
    path = tmp_path / "animation.html"
    layout.save(str(path), resources="inline")
    html = path.read_text()
    assert "quarter_car:frames" in html and "quarter_car:body" in html
