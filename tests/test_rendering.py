"""Top-view renderer (hubev_gym.envs.rendering): frames are well formed and show the loop's state."""

import contextlib
import math

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from baselines.uniform import uniform_torques  # noqa: E402
from hubev_gym.config import load_scenario  # noqa: E402
from hubev_gym.envs.rendering import _DRIVE, _REGEN, INSET_RECT, TopViewRenderer  # noqa: E402
from hubev_gym.plant.vehicle import S_PSI, S_TORQUE, S_X, S_Y  # noqa: E402
from hubev_gym.simulation import ClosedLoop  # noqa: E402

W, H = 640, 480
BODY_RGB = np.array([0xF2, 0xC2, 0x30])  # the renderer's car body fill


def make(name: str, **kw) -> tuple[ClosedLoop, TopViewRenderer]:
    loop = ClosedLoop(load_scenario(name), record=False)
    return loop, TopViewRenderer(loop, width_px=W, height_px=H, **kw)


def drive(loop: ClosedLoop, steps: int, renderer: TopViewRenderer | None = None, every: int = 25) -> None:
    for k in range(steps):
        if loop.done:
            break
        loop.step(uniform_torques(loop.context))
        if renderer is not None and k % every == 0:
            renderer.render()


def car_mask(frame: np.ndarray) -> np.ndarray:
    return np.all(frame == BODY_RGB, axis=-1)


def mask_orientation_deg(mask: np.ndarray) -> float:
    """Long-axis direction of a pixel blob (x right, y up) from its second moments."""
    rows, cols = np.nonzero(mask)
    x, y = cols - cols.mean(), -(rows - rows.mean())
    return math.degrees(0.5 * math.atan2(2.0 * np.mean(x * y), np.mean(x * x) - np.mean(y * y)))


def n_colours(frame: np.ndarray) -> int:
    return len(np.unique(frame.reshape(-1, 3), axis=0))


@pytest.mark.parametrize("name", ["dlc_low_mu", "dlc_high_mu", "iso3888_1_dry", "dlc_mu_drop"])
def test_frame_is_well_formed_and_shows_the_car(name):
    loop, r = make(name, phase_region=(0.3, 0.15))
    drive(loop, 250, r)
    frame = r.render(kappa_c=0.1)
    assert frame.shape == (H, W, 3) and frame.dtype == np.uint8
    assert n_colours(frame) >= 8  # road, lines, car, wheels, bars, text, inset, ...
    mask = car_mask(frame)
    # body 4.5 m x 1.8 m at 640 px / 60 m: ~900 px, partly covered by the wheels
    assert 300 < mask.sum() < 2000
    row, col = r.world_to_pixel(loop.plant.state[S_X], loop.plant.state[S_Y])
    rows, cols = np.nonzero(mask)
    assert abs(rows.mean() - row) < 6 and abs(cols.mean() - col) < 10  # body centre is near the CG
    r.close()


def test_car_pose_follows_the_state():
    loop, r = make("iso3888_1_dry")
    drive(loop, 30)
    a = r.render()
    # into the lane change: the heading turns left by several degrees
    for _ in range(400):
        drive(loop, 1)
        if math.degrees(loop.plant.state[S_PSI]) > 6.0 or loop.done:
            break
    psi_b = math.degrees(loop.plant.state[S_PSI])
    assert psi_b > 6.0
    b = r.render()
    ma, mb = car_mask(a), car_mask(b)
    assert (ma ^ mb).sum() > 0.1 * ma.sum()  # the car's pixels changed
    assert abs(mask_orientation_deg(mb) - psi_b) < 2.5
    assert abs(mask_orientation_deg(ma)) < 2.5
    assert np.mean(np.any(a != b, axis=-1)) > 0.01  # the scene moved under the camera
    # the cones are drawn (orange markers) in the ISO layout
    cone = np.array([0xFF, 0x7F, 0x0E])
    assert np.any(np.all(np.abs(b.astype(int) - cone) <= 8, axis=-1))
    r.close()


def test_mu_patches_colour_the_road():
    loop, r = make("dlc_mu_drop")  # μ = 0.8 up to X = 45 m, 0.25 beyond
    while loop.plant.state[S_X] < 38.0:
        drive(loop, 1)
    frame = r.render()
    y_off = loop.plant.state[S_Y] + 12.0  # well off the lane, clear of the text and the inset
    dry = frame[r.world_to_pixel(30.0, y_off)].astype(int)
    snow = frame[r.world_to_pixel(60.0, y_off)].astype(int)
    assert np.abs(dry - snow).sum() > 60
    assert snow[2] - snow[0] > dry[2] - dry[0] + 30  # low μ is tinted blue
    # the same holds between whole roads: μ = 0.2 vs μ = 0.8
    low, high = [make(n) for n in ("dlc_low_mu", "dlc_high_mu")]
    px = [rend.render()[120, 40].astype(int) for _, rend in (low, high)]   # off the lane, clear of labels
    assert px[0][2] - px[0][0] > px[1][2] - px[1][0] + 30
    for _, rend in (low, high, (loop, r)):
        rend.close()


def test_status_line_reset_and_show():
    loop, r = make("dlc_high_mu", phase_region=(0.3, 0.15))
    drive(loop, 100, r)
    plain, with_kappa = r.render(), r.render(kappa_c=0.25)
    diff_rows = np.nonzero(np.any(plain != with_kappa, axis=(1, 2)))[0]
    assert diff_rows.size and diff_rows.max() < 40  # only the status line changes
    loop.reset()
    r.reset()
    fresh = r.render()
    assert fresh.shape == (H, W, 3) and n_colours(fresh) >= 8
    import matplotlib.pyplot as plt

    headless = plt.get_backend().lower() == "agg"
    with pytest.warns(RuntimeWarning, match="non-interactive") if headless else contextlib.nullcontext():
        r.show(fresh)
    r.show(r.render())
    r.close()
    assert not plt.get_fignums()



def test_mu_labels_on_each_surface():
    loop, r = make("dlc_mu_drop")  # μ = 0.8 up to X = 45 m, 0.25 beyond
    while loop.plant.state[S_X] < 38.0:
        drive(loop, 1)
    frame = r.render()
    labels = {text: (row, col) for row, col, text in r._mu_labels}
    assert set(labels) == {"μ = 0.80", "μ = 0.25"}
    (_, c_dry), (_, c_ice) = labels["μ = 0.80"], labels["μ = 0.25"]
    assert c_dry < r.world_to_pixel(45.0, 0.0)[1] <= c_ice   # each label on its own surface
    for row, col in labels.values():
        assert 20 < row < H // 4   # below the status line, far from the car
        assert np.any(frame[row:row + 14, col:col + 60].min(axis=-1) < 80)   # dark text on its box
    r.close()


def test_torque_panel_bars_are_labelled_and_proportional():
    """Bottom-left panel: one bar per wheel whose length is T / T_lim (green driving, red
    regenerating), several pixels thick."""
    loop, r = make("dlc_high_mu")
    drive(loop, 20)
    limit = np.asarray(loop.context.torque_limit_nm, dtype=float)
    fractions = np.array([0.5, -0.25, 0.0, 1.0])
    loop.plant.state[S_TORQUE:S_TORQUE + 4] = fractions * limit
    frame = r.render()
    panel = frame[int(0.65 * H):, : W // 2].astype(int)   # below the car and its own bars

    def runs(colour):
        hit = np.all(np.abs(panel - np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])) <= 2, axis=-1)
        rows = np.nonzero(hit.any(axis=1))[0]
        return hit, rows

    green, g_rows = runs(_DRIVE)
    red, r_rows = runs(_REGEN)
    assert g_rows.size >= 2 * 6 and r_rows.size >= 6   # two green bars and a red one, >= 6 px thick
    lengths = {}
    for name, hit, rows in (("drive", green, g_rows), ("regen", red, r_rows)):
        groups = np.split(rows, np.nonzero(np.diff(rows) > 1)[0] + 1)
        lengths[name] = [int(hit[g].sum(axis=1).max()) for g in groups]
    fl, rr = lengths["drive"]   # rows in FL, FR, RL, RR order: FL (0.5) above RR (1.0)
    (fr,) = lengths["regen"]
    assert rr == pytest.approx(2 * fl, abs=2) and fl == pytest.approx(2 * fr, abs=2)
    assert rr >= 40   # a full bar is readable, not a few pixels
    r.close()


def test_phase_inset_is_readable():
    loop, r = make("dlc_high_mu", phase_region=(0.3, 0.15))
    drive(loop, 100, r)
    r.render()
    assert INSET_RECT[2] * W >= 160 and INSET_RECT[3] * H >= 160   # px
    assert r._phase_label[0].startswith("phase plane") and "dβ/dt ±" in r._phase_label[1]
    assert r._phase.get_linewidth() >= 1.2 and r._phase_now.get_markersize() >= 4
    r.close()
