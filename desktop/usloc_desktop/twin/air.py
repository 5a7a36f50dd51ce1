"""Sound in air: speed and absorption as functions of temperature, humidity and pressure.

The world uses these as the truth; the tag assumes the paper's linear eq. (2). The difference
(about 0.03 m/s at 20 C / 50 % RH, more away from it) is a real error source that calibration
absorbs, as it does on the bench.

- Speed: O. Cramer, "The variation of the specific heat ratio and the speed of sound in air with
  temperature, pressure, humidity, and CO2 concentration", J. Acoust. Soc. Am. 93 (1993) 2510,
  eq. (15) with its coefficients; water vapour mole fraction from the enhancement factor and
  saturation pressure given there (Giacomo 1982).
- Absorption: ISO 9613-1:1993, eq. (3)-(5) and Annex B (saturation vapour pressure): about
  1.3 dB/m at 40 kHz, 20 C, 50 % RH."""
import numpy as np

P_REF_KPA = 101.325
T0_K = 293.15  # ISO 9613-1 reference temperature
T01_K = 273.16  # triple point of water

_CRAMER = (331.5024, 0.603055, -0.000528, 51.471935, 0.1495874, -0.000782, -1.82e-7, 3.73e-8,
           -2.93e-10, -85.20931, -0.228525, 5.91e-5, -2.835149, -2.15e-13, 29.179762, 0.000486)


def water_mole_fraction(temp_c, rh, p_kpa=P_REF_KPA):
    """Mole fraction of water vapour (0..1) at relative humidity rh (%)."""
    t_k = temp_c + 273.15
    p_pa = p_kpa * 1e3
    psv = np.exp(1.2378847e-5 * t_k ** 2 - 1.9121316e-2 * t_k + 33.93711047 - 6.3431645e3 / t_k)
    f = 1.00062 + 3.14e-8 * p_pa + 5.6e-7 * temp_c ** 2
    return rh / 100.0 * f * psv / p_pa


def speed_of_sound(temp_c, rh, p_kpa=P_REF_KPA, co2=0.0004):
    """Speed of sound in m/s (Cramer 1993, valid 0-30 C, 60-110 kPa, up to 6 % water)."""
    a = _CRAMER
    t = temp_c
    xw = water_mole_fraction(temp_c, rh, p_kpa)
    p = p_kpa * 1e3
    return (a[0] + a[1] * t + a[2] * t * t + (a[3] + a[4] * t + a[5] * t * t) * xw
            + (a[6] + a[7] * t + a[8] * t * t) * p + (a[9] + a[10] * t + a[11] * t * t) * co2
            + a[12] * xw * xw + a[13] * p * p + a[14] * co2 * co2 + a[15] * xw * p * co2)


def absorption_db_per_m(f_hz, temp_c, rh, p_kpa=P_REF_KPA):
    """Pure-tone atmospheric absorption coefficient in dB/m (ISO 9613-1 eq. 5)."""
    t = temp_c + 273.15
    pa = p_kpa / P_REF_KPA
    c = -6.8346 * (T01_K / t) ** 1.261 + 4.6151  # Annex B: log10(psat / pr)
    h = rh * 10.0 ** c / pa  # molar concentration of water vapour, %
    fr_o = pa * (24.0 + 4.04e4 * h * (0.02 + h) / (0.391 + h))
    fr_n = pa * (t / T0_K) ** -0.5 * (
        9.0 + 280.0 * h * np.exp(-4.170 * ((t / T0_K) ** (-1.0 / 3.0) - 1.0)))
    f2 = f_hz * f_hz
    return 8.686 * f2 * (1.84e-11 / pa * (t / T0_K) ** 0.5 + (t / T0_K) ** -2.5 * (
        0.01275 * np.exp(-2239.1 / t) / (fr_o + f2 / fr_o)
        + 0.1068 * np.exp(-3352.0 / t) / (fr_n + f2 / fr_n)))
