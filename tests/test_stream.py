"""Controller streams: the recorded stream's spline against its vector form, its path."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from drfctl.mcapio.recording import load_stream

RECORDINGS = Path(__file__).parent.parent / "recordings"


@pytest.fixture(scope="module")
def recorded():
    return load_stream(RECORDINGS / "circle_0.85.mcap").stream


def vector_form(stream, gamma):
    """The cubic Hermite spline and slerp of the recorded stream, written with arrays."""
    g = stream.samples.gamma
    gamma = min(max(gamma, 0.0), stream.t_end)
    i = int(np.clip(np.searchsorted(g, gamma, side="right") - 1, 0, len(g) - 2))
    h = g[i + 1] - g[i]
    s = min(max((gamma - g[i]) / h, 0.0), 1.0)
    p, m = stream.samples.position, stream._tangents
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    e00, e10, e01, e11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
    R0, xi = stream.samples.rotation[i], stream._log_rot[i]
    return (
        h00 * p[i] + h10 * h * m[i] + h01 * p[i + 1] + h11 * h * m[i + 1],
        (d00 * p[i] + d10 * h * m[i] + d01 * p[i + 1] + d11 * h * m[i + 1]) / h,
        (e00 * p[i] + e10 * h * m[i] + e01 * p[i + 1] + e11 * h * m[i + 1]) / h**2,
        R0 @ pin.exp3(s * xi),
        R0 @ xi / h,
    )


def test_recorded_setpoint_is_the_vector_form_to_the_bit(recorded, rng):
    gammas = np.concatenate(
        [rng.uniform(-0.1, recorded.t_end + 0.1, 300), recorded.samples.gamma[:20]]
    )
    for gamma in gammas:
        sp = recorded.setpoint(float(gamma))
        position, dpos, ddpos, rotation, omega = vector_form(recorded, float(gamma))
        assert np.array_equal(sp.position, position)
        assert np.array_equal(sp.dpos, dpos)
        assert np.array_equal(sp.ddpos, ddpos)
        assert np.array_equal(sp.rotation, rotation)
        assert np.array_equal(sp.omega, omega)


def test_recorded_setpoint_interpolates_the_samples(recorded):
    samples = recorded.samples
    for k in range(0, len(samples.gamma), 37):
        sp = recorded.setpoint(float(samples.gamma[k]))
        np.testing.assert_allclose(sp.position, samples.position[k], atol=1e-15)
        np.testing.assert_allclose(sp.rotation, samples.rotation[k], atol=1e-12)


def test_recorded_path_is_the_spline_subsampled(recorded):
    curve = recorded.path.moves[0].curve
    g = recorded.samples.gamma
    k = 5  # the points of interval k: the polyline's points 8k ... 8k + 7
    fine = np.linspace(g[k], g[k + 1], recorded.SUBSAMPLES, endpoint=False)
    expected = np.array([recorded.setpoint(float(x)).position for x in fine])
    start = int(np.flatnonzero((curve.points == expected[0]).all(axis=1))[0])
    assert np.array_equal(curve.points[start : start + len(fine)], expected)


def test_the_compiled_spline_is_the_python_one_to_the_bit(recorded, rng):
    """hermite_motion (drfctl/_kernels.c) against RecordedStream._setpoint / _pose: random
    times, every sample time and its two neighbouring floats, outside the ends, -0.0, NaN, inf."""
    g = recorded.samples.gamma
    gammas = [
        *rng.uniform(-0.1, recorded.t_end + 0.1, 300).tolist(),
        *g.tolist(),
        *np.nextafter(g, -1.0).tolist(),
        *np.nextafter(g, 10.0).tolist(),
        -0.0,
        float("nan"),
        float("inf"),
    ]
    for gamma in gammas:
        for got, want in zip(
            recorded._setpoint_compiled(gamma), recorded._setpoint(gamma), strict=True
        ):
            np.testing.assert_array_equal(got, want)
            np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
        got, want = recorded._pose_compiled(gamma), recorded._pose(gamma)
        np.testing.assert_array_equal(got.position, want.position)
        np.testing.assert_array_equal(got.rotation, want.rotation)


def test_the_compiled_setpoints_share_their_constant_arrays_read_only(recorded):
    """A recorded path's rate of turn is constant in an interval and its derivative zero:
    the compiled setpoints hand out the interval's own omega and one zero domega, read-only
    (a reader writing into a memoised setpoint would change it for every other reader)."""
    a, b = recorded._setpoint_compiled(0.1), recorded._setpoint_compiled(0.1 + 1e-9)
    assert a.omega is b.omega and a.domega is b.domega
    for array in (a.omega, a.domega):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    assert not a.domega.any()
    np.testing.assert_array_equal(a.omega, recorded._setpoint(0.1).omega)


def test_the_compiled_spline_refuses_arrays_of_other_sizes(recorded):
    from drfctl._kernels import hermite_motion

    grid, positions, tangents, logs = recorded._spline
    out = [np.empty(3) for _ in range(4)]
    with pytest.raises(ValueError, match="positions"):
        hermite_motion(grid, positions[:-1], tangents, logs, 0.1, *out)
    with pytest.raises(ValueError, match="logs"):
        hermite_motion(grid, positions, tangents, logs[:-1], 0.1, *out)
    with pytest.raises(ValueError, match="grid"):
        hermite_motion(grid[:1], positions[:1], tangents[:1], logs[:0], 0.1, *out)
    with pytest.raises(ValueError, match="ddpos"):
        hermite_motion(grid, positions, tangents, logs, 0.1, *out[:3], np.empty(4))
