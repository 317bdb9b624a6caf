"""Paper figures (hubev_gym.tools.figures): seven valid PNGs from closed-loop histories; input checks."""

import sys

import numpy as np
import pytest
from matplotlib.image import imread

from baselines.uniform import uniform_torques
from hubev_gym.config import load_scenario
from hubev_gym.maneuvers.path import cone_layout
from hubev_gym.simulation import ClosedLoop
from hubev_gym.tools import figures
from hubev_gym.tools.figures import FIGURE_FILES, REQUIRED_COLUMNS, PhaseRegion, paper_figures

REGION = PhaseRegion(slope_per_s=5.0, half_width_radps=0.05, coordination_ratio=0.6)


@pytest.fixture(scope="module")
def loop_runs():
    """A 150-step uniform-allocation run, and a second one (no MPC) carrying the optional
    κ_c and ASR columns a policy may add."""
    runs = {}
    for label, upper in (("uniform", "mpc"), ("proposed", "none")):
        loop = ClosedLoop(load_scenario("dlc_high_mu"), upper_layer=upper)
        ctx = loop.reset()
        for _ in range(150):
            ctx = loop.step(uniform_torques(ctx)).context
        runs[label] = dict(loop.history)
    h = runs["proposed"]
    n = h["t_s"].size
    h["kappa_c"] = np.clip(np.abs(h["beta_dot_radps"]) / 0.01, 0.0, 1.0)
    h["asr_active_fl"] = (np.arange(n) % 50 < 10).astype(float)
    return loop, runs


def _check_png(path):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300 and img.shape[2] in (3, 4)
    rgb = np.round(255 * img[..., :3]).astype(np.uint32)
    assert np.ptp(rgb.reshape(-1, 3), axis=0).max() > 128  # not one colour
    codes = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    assert np.unique(codes).size > 20  # lines, text and markers in several colours


def test_paper_figures_write_seven_pngs(loop_runs, tmp_path):
    loop, runs = loop_runs
    had_pyplot = "matplotlib.pyplot" in sys.modules
    out = tmp_path / "figs" / "scenario1"  # created, parents too
    written = paper_figures(runs, out, path=loop.path, corridor=loop.path.corridor,
                            phase_region=REGION, title="Scenario 1")
    assert [p.name for p in written] == list(FIGURE_FILES)
    assert all(p.parent == out for p in written)
    for p in written:
        _check_png(p)
    if not had_pyplot:
        assert "matplotlib.pyplot" not in sys.modules  # object API only, no pyplot state


def test_cone_corridor_and_minimal_run(loop_runs, tmp_path):
    """ISO 3888-1 cones and a run with only the required columns (no κ_c, no region): the two
    figures these change, through the module's figure functions (cheaper than all seven)."""
    _, runs = loop_runs
    minimal = figures.validated_runs({"only": {c: runs["uniform"][c] for c in REQUIRED_COLUMNS}})
    cones = cone_layout(load_scenario("iso3888_1_dry").scenario.path)
    for name, (fig, _) in (("cones.png", figures._trajectory(minimal, None, cones)),
                           ("phase.png", figures._phase_plane(minimal, None))):
        fig.savefig(tmp_path / name, dpi=figures.DPI)
        _check_png(tmp_path / name)
    with pytest.raises(TypeError, match="corridor"):
        figures._trajectory(minimal, None, corridor=object())


def test_invalid_inputs_raise_before_writing(loop_runs, tmp_path):
    _, runs = loop_runs
    out = tmp_path / "never"
    with pytest.raises(ValueError, match="empty"):
        paper_figures({}, out)
    broken = dict(runs["uniform"])
    del broken["slip_ratio_rl"]
    with pytest.raises(ValueError, match=r"'broken'.*'slip_ratio_rl'"):
        paper_figures({"ok": runs["uniform"], "broken": broken}, out)
    short = dict(runs["proposed"], kappa_c=runs["proposed"]["kappa_c"][:-1])
    with pytest.raises(ValueError, match=r"'short'.*'kappa_c'"):
        paper_figures({"short": short}, out)
    empty = {c: np.array([]) for c in REQUIRED_COLUMNS}
    with pytest.raises(ValueError, match=r"'empty'.*no samples"):
        paper_figures({"empty": empty}, out)
    with pytest.raises(ValueError, match="coordination_ratio"):
        paper_figures(runs, out, phase_region=REGION._replace(coordination_ratio=1.0))
    assert not out.exists()


# ------------------------------------------------------------------ what a reader must be able to see
def _figure_functions(runs):
    """Every figure of paper_figures, built from checked ``runs`` (name → Figure)."""
    return {
        "trajectory": figures._trajectory(runs, None, None)[0],
        "yaw_rate": figures._yaw_rate(runs)[0],
        "sideslip": figures._sideslip(runs)[0],
        "phase_plane": figures._phase_plane(runs, REGION)[0],
        "wheel_torques": figures._per_wheel(runs, figures.TORQUE_CMD, "T", "torques")[0],
        "slip_ratios": figures._per_wheel(runs, figures.SLIP, "s", "slip", shade=figures.ASR)[0],
        "power_loss": figures._power_loss(runs)[0],
    }


def _lines(fig, gid):
    return [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid]


def _legend_texts(fig):
    return [t.get_text() for lg in fig.legends for t in lg.get_texts()]


def test_identical_traces_stay_visible_in_every_figure(loop_runs):
    """Two policies with the same history (scenario 1's case): in every figure both are drawn, and
    wherever they share an axes their lines differ in line style or marker; the four wheels'
    lines differ the same way in the per-wheel figures."""
    _, runs = loop_runs
    same = figures.validated_runs({"reference": runs["uniform"], "uniform": dict(runs["uniform"])})
    for name, fig in _figure_functions(same).items():
        if name in ("wheel_torques", "slip_ratios"):   # one panel per run, one line per wheel
            assert [ax.get_title() for ax in fig.axes] == ["reference", "uniform"], name
            for ax in fig.axes:
                wheels = [ln for ln in ax.get_lines() if str(ln.get_gid()).startswith("wheel:")]
                assert len({(str(ln.get_linestyle()), ln.get_marker()) for ln in wheels}) == 4, name
            continue
        a, b = _lines(fig, "run:reference"), _lines(fig, "run:uniform")
        assert a and len(a) == len(b), name
        for la, lb in zip(a, b, strict=True):
            assert la.axes is lb.axes and la.get_visible() and lb.get_visible()
            assert (la.get_linestyle(), la.get_marker()) != (lb.get_linestyle(), lb.get_marker()), name
            assert la.get_markevery() != lb.get_markevery()   # markers staggered, not stacked


def test_legends_outside_the_data_and_desired_is_not_reference(loop_runs):
    """No legend inside an axes; the figure legends overlap no axes; γ_d and the path are
    'desired', so 'reference' names only the policy; tracking figures have an error panel."""
    loop, runs = loop_runs
    checked = figures.validated_runs({"reference": runs["uniform"], "proposed": runs["proposed"]})
    figs = _figure_functions(checked)
    figs["trajectory"] = figures._trajectory(checked, loop.path, loop.path.corridor)[0]
    for name, fig in figs.items():
        renderer = fig.canvas.get_renderer()
        fig.draw(renderer)
        assert all(ax.get_legend() is None for ax in fig.axes), name
        assert len(fig.legends) == 1, name
        box = fig.legends[0].get_window_extent(renderer)
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), (name, ax.get_title())
        texts = _legend_texts(fig)
        expected = [] if name in ("wheel_torques", "slip_ratios") else ["reference"]   # panel titles there
        assert [t for t in texts if "reference" in t] == expected, (name, texts)
    assert r"desired $\gamma_d$" in _legend_texts(figs["yaw_rate"])
    assert "desired path" in _legend_texts(figs["trajectory"])
    yaw = figs["yaw_rate"].axes[1]   # the error panel
    err = _lines(figs["yaw_rate"], "run:reference")[1].get_ydata()
    np.testing.assert_allclose(err, runs["uniform"]["yaw_rate_radps"] - runs["uniform"]["yaw_rate_ref_radps"])
    assert r"\gamma_d" in yaw.get_ylabel()
    dev = _lines(figs["trajectory"], "run:reference")[1]   # the lateral-deviation panel
    np.testing.assert_array_equal(dev.get_ydata(), runs["uniform"]["lateral_error_m"])


def test_anti_slip_legend_only_where_it_acted(loop_runs):
    _, runs = loop_runs
    never = dict(runs["proposed"], **{f"asr_active_{w}": np.zeros_like(runs["proposed"]["t_s"])
                                     for w in figures.WHEELS})
    fig = figures._per_wheel(figures.validated_runs({"quiet": never, "uniform": runs["uniform"]}),
                             figures.SLIP, "s", "slip", shade=figures.ASR)[0]
    assert not [t for t in _legend_texts(fig) if "anti-slip" in t.lower() or "asr" in t.lower()]
    assert not any(ax.collections for ax in fig.axes)   # no shading either
    fig = figures._per_wheel(figures.validated_runs({"proposed": runs["proposed"]}),
                             figures.SLIP, "s", "slip", shade=figures.ASR)[0]   # FL only acted
    assert [t for t in _legend_texts(fig) if "anti-slip" in t] == ["anti-slip active FL"]


def test_stopped_runs_are_marked_in_the_energy_bars(loop_runs):
    """A run that stopped early is named with its stop time and reason and its bars are hatched;
    without a reason, a run ending short of the path's end is found from its station; the energy
    per distance is shown."""
    loop, runs = loop_runs
    full = runs["uniform"]
    n = full["t_s"].size // 2
    short = {k: v[:n] for k, v in full.items()}
    checked = figures.validated_runs({"done": full, "spun": short}, outcomes={"spun": "spin_out"})
    assert [r.stopped for r in checked] == [None, f"stopped at {short['t_s'][-1]:.1f} s (spin-out)"]
    fig = figures._power_loss(checked)[0]
    bars = [p for ax in fig.axes[2:] for p in ax.patches]
    assert [bool(p.get_hatch()) for p in bars] == [False, True, False, True]
    labels = [t.get_text() for ax in fig.axes[2:] for t in ax.texts]
    assert sum("stopped at" in t and "(spin-out)" in t for t in labels) == 2
    assert sum("kJ/km" in t for t in labels) == 2
    per_km = 1e-3 * full["motor_loss_j"][-1] / (1e-3 * full["station_m"][-1])
    assert f"{per_km:.0f} kJ/km" in labels[2]
    assert "stopped early (hatched)" in _legend_texts(fig)
    # station-based: the 150-step runs end far short of the DLC's end; no reason is known
    inferred = figures.validated_runs({"spun": short}, path=loop.path)
    assert inferred[0].stopped == f"stopped at {short['t_s'][-1]:.1f} s"
    assert figures.validated_runs({"x": short}, outcomes={"x": "completed"})[0].stopped is None


def test_markers_are_spaced_by_samples_not_by_drawn_length():
    from hubev_gym.tools.figures import MARKER_SPACING, marker_every

    start, step = marker_every(2500, MARKER_SPACING, 0.5)
    assert 7 <= len(range(start, 2500, step)) <= 9  # about 1/spacing markers, however the line wiggles
    assert marker_every(3, MARKER_SPACING, 0.5)[1] == 1 and marker_every(0, MARKER_SPACING, 0.5) == (0, 1)
