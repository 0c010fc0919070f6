"""The named layout of the paper's 22-state vector, its 21-dim tangent (error state) and its
18-dim noise (Sec. 2, Eqs. 4-9), so that code says ``STATE.quat`` rather than ``x[6:10]``.

State ``x (22,)``: position [lat rad, lon rad, h m], velocity NED [m/s], attitude quaternion
q_b^n (scalar first), then the four sensor-error blocks: gyro bias [rad/s], accelerometer bias
[m/s^2], gyro scale factor [-], accelerometer scale factor [-].

Tangent ``dx (21,)`` (the covariance's coordinates, :class:`jaxnav.ins.InsSpace`): position
offset NED [m], velocity [m/s], attitude rotation vector in the navigation frame [rad], then the
same four sensor-error blocks.

Noise ``w (18,)``: velocity random walk, angle random walk, then the driving noise of the four
Gauss-Markov blocks, in the order of :meth:`jaxnav.ins.ImuErrorSpec.noise_std`.
"""

from __future__ import annotations

__all__ = ["STATE", "TANGENT", "NOISE", "STATE_DIM", "TANGENT_DIM", "NOISE_DIM"]


class _Layout:
    """Named slices (class attributes; read-only by convention)."""

    def __setattr__(self, name, value):
        raise AttributeError("the INS layout is fixed")

    def __repr__(self):
        items = {k: v for k, v in type(self).__dict__.items() if isinstance(v, slice)}
        body = ", ".join(f"{k}={v.start}:{v.stop}" for k, v in items.items())
        return f"{type(self).__name__}({body})"


class _StateLayout(_Layout):
    pos = slice(0, 3)
    vel = slice(3, 6)
    quat = slice(6, 10)
    gyro_bias = slice(10, 13)
    accel_bias = slice(13, 16)
    gyro_scale = slice(16, 19)
    accel_scale = slice(19, 22)
    nav = slice(0, 10)  # position, velocity, attitude
    sensor = slice(10, 22)  # the four sensor-error blocks


class _TangentLayout(_Layout):
    pos = slice(0, 3)
    vel = slice(3, 6)
    att = slice(6, 9)
    gyro_bias = slice(9, 12)
    accel_bias = slice(12, 15)
    gyro_scale = slice(15, 18)
    accel_scale = slice(18, 21)
    nav = slice(0, 9)
    sensor = slice(9, 21)


class _NoiseLayout(_Layout):
    vel = slice(0, 3)  # velocity random walk (accelerometer white noise)
    att = slice(3, 6)  # angle random walk (gyro white noise)
    gm = slice(6, 18)  # Gauss-Markov driving noise of the sensor errors


#: Slices of the 22-state vector.
STATE = _StateLayout()
#: Slices of the 21-dim tangent (error state, covariance coordinates).
TANGENT = _TangentLayout()
#: Slices of the 18-dim process noise.
NOISE = _NoiseLayout()
STATE_DIM = 22
TANGENT_DIM = 21
NOISE_DIM = 18
#: The sensor-error blocks in order, with their names in the KF-GINS outputs.
SENSOR_BLOCKS = ("gyro_bias", "accel_bias", "gyro_scale", "accel_scale")
