"""Time of flight -> distance: the paper's eq. (1) and (2), generalised with calibration terms.

The capture starts t0 after the radio trigger (dead zone + radio latency, 2944 us in the paper)
and takes a sample every ts (4 us). An arrival at window start `index` (samples) means the sound
flew t0 + index * ts: d = v * (t0 + index * ts) * scale + offset."""

T0_US = 2944.0  # the paper's dead zone + radio latency
TS_US = 4.0  # sample period: 250 kS/s
TEMP_C = 20.0  # the air assumed when none is measured
RH = 50.0  # relative humidity, %


def speed_of_sound(temp_c=TEMP_C, rh=RH):
    """Speed of sound in air, m/s (paper eq. 2): 331.4 + 0.6 T + 0.0124 RH."""
    return 331.4 + 0.6 * temp_c + 0.0124 * rh


def distance_mm(index, temp_c=TEMP_C, rh=RH, t0_us=T0_US, ts_us=TS_US, scale=1.0,
                offset_mm=0.0):
    """Distance in mm for an arrival at window start `index` (samples, may be fractional)."""
    # v [m/s] * t [us] = 1e-3 mm
    return speed_of_sound(temp_c, rh) * (t0_us + index * ts_us) * 1e-3 * scale + offset_mm


def index_for_distance(distance_mm, temp_c=TEMP_C, rh=RH, t0_us=T0_US, ts_us=TS_US, scale=1.0,
                       offset_mm=0.0):
    """Inverse of distance_mm: the window start (float samples) where a range would arrive."""
    t_us = (distance_mm - offset_mm) / scale / (speed_of_sound(temp_c, rh) * 1e-3)
    return (t_us - t0_us) / ts_us
