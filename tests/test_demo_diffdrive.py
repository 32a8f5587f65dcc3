import numpy as np
import pytest

from kineverse.demos import diffdrive

R, L = diffdrive.WHEEL_RADIUS, diffdrive.WHEEL_SEPARATION


def unicycle(wl, wr, t):
    """Closed-form pose of a differential drive from the origin after time t."""
    v, w = R / 2 * (wl + wr), R / L * (wr - wl)
    if abs(w) < 1e-15:
        return np.array([v * t, 0.0, 0.0])
    return np.array([v / w * np.sin(w * t), v / w * (1 - np.cos(w * t)), w * t])


@pytest.fixture(scope="module")
def paths():
    return diffdrive.simulate(diffdrive.COMMANDS, steps=100, dt=0.1)


def test_every_step_matches_the_unicycle_solution(paths):
    assert paths.shape == (6, 101, 3)
    for (wl, wr), path in zip(diffdrive.COMMANDS, paths, strict=True):
        for k in range(101):
            np.testing.assert_allclose(path[k], unicycle(wl, wr, 0.1 * k), atol=1e-8)


def test_straight_commands_drive_0_4_m_along_x(paths):
    for i in (0, 3):
        wl, wr = diffdrive.COMMANDS[i]
        length = np.sum(np.linalg.norm(np.diff(paths[i][:, :2], axis=0), axis=1))
        assert length == pytest.approx(abs(R / 2 * (wl + wr)) * 10.0, rel=1e-9)
        assert np.allclose(paths[i][:, 1:], 0.0)
        assert np.sign(paths[i][-1, 0]) == np.sign(wl)


def test_one_wheel_commands_turn_about_the_standing_wheel(paths):
    for i in (1, 2, 4, 5):
        wl, wr = diffdrive.COMMANDS[i]
        v, w = R / 2 * (wl + wr), R / L * (wr - wl)
        radius = abs(v / w)
        assert radius == pytest.approx(L / 2)  # one wheel stands still: pivot about it
        centre = np.array([0.0, v / w])
        dist = np.linalg.norm(paths[i][:, :2] - centre, axis=1)
        np.testing.assert_allclose(dist, radius, atol=1e-8)
        assert paths[i][-1, 2] == pytest.approx(w * 10.0)


def test_right_wheel_forward_turns_left(paths):
    # (0, +1): only the right wheel drives forward → counter-clockwise, to +y
    i = diffdrive.COMMANDS.index((0.0, 1.0))
    assert paths[i][-1, 2] > 0 and paths[i][-1, 1] > 0


def test_main_writes_the_figure(tmp_path):
    summary = diffdrive.main(tmp_path / "fig" / "dd.png", steps=5, dt=0.1)
    out = tmp_path / "fig" / "dd.png"
    assert out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary["figure"] == str(out)
    assert len(summary["final_poses"]) == 6


def test_the_demo_refuses_empty_or_backward_time_and_titles_the_real_duration(tmp_path):
    import matplotlib.pyplot as plt
    import pytest

    from kineverse import KineverseError
    from kineverse.demos import diffdrive

    for steps, dt in ((0, 0.1), (10, -1.0), (10, 0.0)):
        with pytest.raises(KineverseError, match="--steps ≥ 1 and --dt > 0"):
            diffdrive.main(tmp_path / "x.png", steps=steps, dt=dt)
    titles = []
    original = plt.Axes.set_title
    plt.Axes.set_title = lambda self, t, *a, **k: titles.append(t) or original(self, t, *a, **k)
    try:
        diffdrive.main(tmp_path / "d.png", steps=50, dt=0.1)
    finally:
        plt.Axes.set_title = original
    assert titles and titles[-1].endswith("5 s each")
