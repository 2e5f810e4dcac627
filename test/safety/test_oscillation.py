"""The stance-oscillation detector on synthetic spring torques: a ringing pendulum, the gait's
stance hump, noise."""
import math

import numpy as np

from csea_ros.model.params import SafetyParams
from csea_ros.safety.oscillation import StanceOscillationDetector

T = 0.001


def _detector() -> StanceOscillationDetector:
    sp = SafetyParams()
    return StanceOscillationDetector(sp.oscillation_amplitude_nm, int(sp.oscillation_half_cycles),
                                     sp.oscillation_window_s, sp.oscillation_mean_cutoff_hz, T,
                                     sp.oscillation_filter_hz)


def _first_detection(signal: np.ndarray, holding: bool = True) -> float | None:
    d = _detector()
    for k, x in enumerate(signal):
        if d.update(k * T, float(x), holding):
            return k * T
    return None


def test_a_pendulum_ringing_on_the_spring_is_detected_within_a_second() -> None:
    """The bench pendulum on the locked actuator: sqrt(k_s / I_p) / 2 pi = 3.6 Hz."""
    t = np.arange(0, 2.0, T)
    f = math.sqrt(257.3 / 0.4943) / (2 * math.pi)
    ring = 10.0 + 8.0 * np.sin(2 * math.pi * f * t) * np.exp(-0.1 * t)
    found = _first_detection(ring)
    assert found is not None
    # four half cycles after the first swing: about 2.5 periods, under a second
    assert 1.5 / f < found < 1.0


def test_the_gait_stance_hump_is_no_oscillation() -> None:
    """One loading of the spring per stance (0 -> 25 N m -> 0 in 0.65 s, the thesis's gait)."""
    t = np.arange(0, 0.8, T)
    hump = 25.0 * np.sin(math.pi * np.clip(t / 0.65, 0, 1)) ** 2
    assert _first_detection(hump) is None


def test_noise_inside_the_band_counts_nothing() -> None:
    """The thesis's IMU noise on the raw estimate (13 N m rms, white at 1 kHz) stays well under
    the band after the detector's 8 Hz smoothing."""
    rng = np.random.default_rng(0)
    noise = 10.0 + rng.normal(0.0, 13.0, 20_000)
    assert _first_detection(noise) is None


def test_nothing_is_counted_while_the_brake_is_released() -> None:
    t = np.arange(0, 2.0, T)
    ring = 8.0 * np.sin(2 * math.pi * 3.6 * t)
    assert _first_detection(ring, holding=False) is None
