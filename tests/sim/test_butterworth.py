"""The torque noise's Butterworth low-pass (``armlaws.sim.perturbations.butterworth``): a 2nd-order
Butterworth by its definition, and scipy.signal's design and filter bit for bit on x86-64 (scipy's
x86-64 build fuses no multiply and add; elsewhere to a stated tolerance)."""

from __future__ import annotations

import platform

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.sim.perturbations import butterworth

signal = pytest.importorskip("scipy.signal")

X86 = platform.machine().lower() in ("x86_64", "amd64")
# the noise's cut-off / Nyquist: 2 bandwidth dt, dt = 1 / (20 bandwidth), whatever the bandwidth
NOISE_CUTOFF = 0.1


def same(ours, theirs):
    """``==`` where scipy's compiled filter rounds as numpy does (x86-64), else within 1e-12 relative."""
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    assert ours.dtype == theirs.dtype and ours.shape == theirs.shape
    if X86:
        np.testing.assert_array_equal(ours, theirs)
    else:
        np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-15)


def test_design_is_a_unit_gain_butterworth():
    """Unit gain at DC, -3 dB at the cut-off, both zeros at Nyquist (z = -1), poles inside the unit circle."""
    for cutoff in (0.01, NOISE_CUTOFF, 0.5, 0.9):
        b, a = butterworth.design(cutoff)
        assert a[0] == 1.0
        assert np.sum(b) / np.sum(a) == pytest.approx(1.0, rel=1e-12)
        z = np.exp(1j * np.pi * cutoff)
        h = np.polyval(b, z) / np.polyval(a, z)
        assert abs(h) ** 2 == pytest.approx(0.5, rel=1e-9)
        assert np.polyval(b, -1.0) == pytest.approx(0.0, abs=1e-15)
        assert np.all(np.abs(np.roots(a)) < 1.0)


@pytest.mark.parametrize("cutoff", [NOISE_CUTOFF, 1e-6, 1e-3, 0.25, 0.5, 0.999])
def test_design_is_scipys(cutoff):
    b, a = butterworth.design(cutoff)
    b_scipy, a_scipy = signal.butter(2, cutoff)
    same(b, b_scipy)
    same(a, a_scipy)


def test_design_is_scipys_over_random_cutoffs():
    rng = np.random.default_rng(0)
    for cutoff in np.r_[rng.uniform(1e-4, 0.999, 300), np.geomspace(1e-6, 0.9999, 100)]:
        b, a = butterworth.design(cutoff)
        b_scipy, a_scipy = signal.butter(2, cutoff)
        same(b, b_scipy)
        same(a, a_scipy)


@pytest.mark.parametrize("cutoff", [NOISE_CUTOFF, 0.02, 0.7])
def test_filter_is_lfilter_on_long_random_input(cutoff):
    rng = np.random.default_rng(1)
    b, a = butterworth.design(cutoff)
    x, z = rng.standard_normal(200_000), rng.standard_normal(2)
    y, z_end = butterworth.run(b, a, x, z)
    y_scipy, z_scipy = signal.lfilter(b, a, x, zi=z)
    same(y, y_scipy)
    same(z_end, z_scipy)


def test_filter_in_blocks_is_the_filter_in_one_go():
    """The noise is filtered block by block, its state carried over: the same samples as one call."""
    rng = np.random.default_rng(2)
    b, a = butterworth.design(NOISE_CUTOFF)
    x = rng.standard_normal(1000)
    whole, z_whole = butterworth.run(b, a, x, np.zeros(2))
    first, z = butterworth.run(b, a, x[:300], np.zeros(2))
    second, z = butterworth.run(b, a, x[300:], z)
    np.testing.assert_array_equal(np.r_[first, second], whole)
    np.testing.assert_array_equal(z, z_whole)


@pytest.mark.parametrize("cutoff", [0.0, 1.0, -0.1, float("nan")])
def test_cutoff_outside_zero_one_is_refused(cutoff):
    with pytest.raises(ConfigError, match=r"cutoff=.* must be between 0 and 1"):
        butterworth.design(cutoff)


@pytest.mark.parametrize("bandwidth", [5.0, 2.0, 13.7])
def test_a_seed_draws_the_noise_scipy_drew(bandwidth):
    """The torque noise (``disturbance._Noise``) against the same recipe written with scipy.signal:
    white noise in 1 s blocks at 20 bandwidth, butter(2) and lfilter with its state carried,
    scaled by 1 / the 2-norm of 4001 impulse-response samples, interpolated linearly."""
    from armlaws.sim.perturbations.disturbance import _Noise

    t = np.arange(0.0, 8.0, 0.001)
    noise = _Noise(bandwidth, np.random.default_rng(5))
    ours = np.array([noise(ti) for ti in t])
    rng, dt = np.random.default_rng(5), 1.0 / (20 * bandwidth)
    b, a = signal.butter(2, 2.0 * bandwidth * dt)
    impulse = signal.lfilter(b, a, np.r_[1.0, np.zeros(4000)])
    gain, z = 1.0 / np.sqrt(np.sum(impulse * impulse)), np.zeros(2)
    values = []
    while len(values) < t[-1] / dt + 2:
        block, z = signal.lfilter(b, a, rng.standard_normal(int(round(1.0 / dt))), zi=z)
        values.extend(gain * block)
    x = t / dt
    i = x.astype(int)
    w = x - i
    same(ours, (1.0 - w) * np.array(values)[i] + w * np.array(values)[i + 1])


def test_filters_run_together_are_each_filter_run_alone():
    rng = np.random.default_rng(3)
    cutoffs = [NOISE_CUTOFF, 0.02, 0.7, NOISE_CUTOFF]
    designs = [butterworth.design(c) for c in cutoffs]
    x, z = rng.standard_normal((4, 500)), rng.standard_normal((2, 4))
    y, z_end = butterworth.run_columns(np.array([b for b, _ in designs]).T, np.array([a for _, a in designs]).T, x, z)
    for g, (b, a) in enumerate(designs):
        alone, z_alone = butterworth.run(b, a, x[g], z[:, g])
        np.testing.assert_array_equal(y[g], alone)
        np.testing.assert_array_equal(z_end[:, g], z_alone)


def test_noises_drawn_together_are_the_noises_drawn_alone():
    """``_Noise.extend`` (a batch's noises drawn ahead at once) against each noise drawn as it
    goes: the same samples, the same filter state, whatever was drawn before; a noise listed twice
    is drawn once, to the later time."""
    from armlaws.sim.perturbations.disturbance import _Noise

    def noises():
        out = [_Noise(bw, np.random.default_rng(seed)) for seed, bw in enumerate((5.0, 5.0, 2.0, 5.0, 13.7))]
        out[3](2.5)  # drawn ahead already: three blocks
        return out

    times = [8.0, 0.3, 8.0, 8.0, 4.2]
    alone, together = noises(), noises()
    for noise, t in zip(alone, times, strict=True):
        noise(t)
    _Noise.extend(together + [together[1]], times + [6.0])
    alone[1](6.0)
    for a, b in zip(alone, together, strict=True):
        np.testing.assert_array_equal(b._values, a._values)
        np.testing.assert_array_equal(b._zi, a._zi)
        assert b(3.3) == a(3.3)
