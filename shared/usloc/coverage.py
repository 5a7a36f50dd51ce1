"""Which beacons' beams reach a point: each beacon points along +z (down from the ceiling) and
reaches what lies within its half-angle (35 deg: the transducer's 70 deg beam at -10 dB)."""
import math

HALF_ANGLE_DEG = 35.0  # the paper's beam, 70 deg at -10 dB


def covers(beacon_xyz, point_xyz, half_angle_deg=HALF_ANGLE_DEG):
    """True when the point lies inside the beacon's beam cone (below it, within the half-angle)."""
    dx = point_xyz[0] - beacon_xyz[0]
    dy = point_xyz[1] - beacon_xyz[1]
    dz = point_xyz[2] - beacon_xyz[2]
    if dz <= 0.0:
        return False
    return math.sqrt(dx * dx + dy * dy) <= dz * math.tan(math.radians(half_angle_deg))


def covering(site, point_xyz):
    """Ids of the site's beacons whose beams reach the point, in site order."""
    a = site.beam_half_angle_deg
    return [b.id for b in site.beacons if covers(b.xyz(), point_xyz, a)]
