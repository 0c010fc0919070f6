# jaxnav on a real car drive: raw MEMS IMU (TDK ICM-45686 per the publisher's drive_config.py,
# roof-mounted) + u-blox RTK (RTKLIB .pos, 4 Hz), rtklibexplorer/GNSS_IMU data/drive_0708
# (BSD 3-Clause, see LICENSE.txt and README.md in this folder).
#
#   jaxnav run examples/rtklibexplorer_drive/config.yaml --filter ackf
#   jaxnav evaluate examples/rtklibexplorer_drive/config.yaml
#
# Raw data, read as they are: the CSV (g, deg/s, IMU ms ticks) with its RTKLIB TIMETAG file.
imupath: "imu_1934.csv"
imuformat: "rtklib-csv"
imutag: "imu_1934.csv.tag"
# [s] logging delay. The publisher's imu_t_off is -0.125 s; the filter's innovations (NIS on the
# 1 Hz fixes it uses, 20 s outages every 60 s) favour -0.2 s: mean NIS 20.4 (-0.05), 9.8 (-0.125),
# 5.5 (-0.2), 9.7 (-0.3). The held-back fixes were not used for this choice.
imutimeoffset: -0.2
imumount: [180.0, -6.79, 185.35]  # [deg] [180, 0, 180] + [0, -6.79, 5.35], summed (publisher)
imuresample: 50                # [Hz] integrated from ~100 Hz
imudatarate: 50                # [Hz] after resampling
gnsspath: "gnss_1934_sf.pos"
gnssformat: "rtklib-pos"
gnssdecimate: 4                # every 4th epoch (1 Hz) to the filter, the rest held back
gnssfloat: false               # fixed (Q=1) epochs only
outputpath: "output"
# Alignment (docs/config.md, "alignment"): levelled over the static start (until the GNSS speed
# exceeds 0.2 m/s, less 1 s), heading from the GNSS course once faster than 1 m/s, averaged over
# 1 s. No starttime: the filter starts when the alignment is complete (summary.json and the
# terminal say when, and what the alignment found).
initalign: true
endtime: -1
filter: "ackf"
# No innovation gate: this consumer IMU's error model is imperfect and the filter's NIS on valid
# RTK fixes reaches 98 (mean 5); the default gate (0.999999, NIS 30.7) would reject 4 valid fixes
# and raise the aided horizontal RMS from 0.033 to 0.048 m (docs/guide/faults.md).
gnssgate: 0
# Initial spread. The publisher's drive_config.py (the version of this data snapshot, commit
# c35774d) starts from attitude 10, 10, 100 deg, gyro bias 0.2 deg/s, accel bias 0.2 m/s^2 and
# no scale-factor states: it has no levelling and finds the heading from the GNSS course inside
# the filter. Here the attitude comes from the alignment (levelling on the static start,
# heading from the course; summary.json "alignment"), so it starts far tighter: 2, 2, 10 deg;
# gyro bias 360 deg/h = 0.1 deg/s; accel bias 10000 mGal = 0.1 m/s^2; scale 1000 ppm.
initposstd: [0.05, 0.05, 0.1]
initvelstd: [0.05, 0.05, 0.05]
initattstd: [2.0, 2.0, 10.0]
initbgstd: [360.0, 360.0, 360.0]
initbastd: [10000.0, 10000.0, 10000.0]
initsgstd: [1000.0, 1000.0, 1000.0]
initsastd: [1000.0, 1000.0, 1000.0]
# Noise, translated from the publisher's settings (docs/guide/real-data.md, the noise
# table). drive_config.py gives densities gyro 0.0038 deg/s/sqrt(Hz), accel 70 ug/sqrt(Hz),
# bias 3.8e-5 deg/s/sqrt(Hz) and 7 ug/sqrt(Hz), but its GNSS_IMU.py multiplies each by
# sqrt(imu_sample_rate) = 10 and by imu_noise_factors [1, 2, 4, 2] (attitude, velocity, accel
# bias, gyro bias) before using it as a white-noise density, so the filter it runs has
#   ARW 0.0038 * 10 * 1 deg/s/sqrt(Hz) = 2.28 deg/sqrt(h)       (x 60)
#   VRW 70e-6 g * 10 * 2 = 0.0137 m/s^2/sqrt(Hz) = 0.82 m/s/sqrt(h)   (x 60)
#   bias random walks 7.6e-4 deg/s/sqrt(s) and 2.7e-3 m/s^2/sqrt(s).
# The spread of the 1 s increments at the static start (engine running) agrees: ARW 2.8, 2.2,
# 0.27 deg/sqrt(h), VRW 0.24, 1.06, 0.67 m/s/sqrt(h) (x, y, z body); rounded up below. The bias
# random walks as first-order Gauss-Markov with T = 1 h would be sigma = q sqrt(T/2) = 116 deg/h
# and 11700 mGal; on this drive those give the same median end-of-outage error (2.1 m) but a
# worse worst case (9.3 m against 4.4 m for 20 s outages), so the unscaled densities are used:
# 3.8e-5 deg/s/sqrt(s) and 7 ug/sqrt(s) -> 5.8 deg/h and 291 mGal. Scale factors: 1000 ppm.
imunoise:
  arw: [3.0, 3.0, 0.5]
  vrw: [1.0, 1.0, 1.0]
  gbstd: [5.8, 5.8, 5.8]
  abstd: [291.0, 291.0, 291.0]
  gsstd: [1000.0, 1000.0, 1000.0]
  asstd: [1000.0, 1000.0, 1000.0]
  corrtime: 1.0
antlever: [0.0, -0.05, 0.0]    # [m] antenna from the IMU, body frame (uncertain, publisher)
# Aids (docs/config.md). This is a car: the non-holonomic constraint holds (the mounting above
# already makes the body frame the car's), and it carries most of the gain in outages (docs/guide/real-data.md). The .pos velocity std (sdvn.. ~0.05 m/s) are optimistic for the filter's
# velocity innovations (mean NIS 14 for 3 expected); 0.15 m/s gives 1.3. NHC std 0.05 m/s gives
# a mean NIS of 2.1 (2 expected).
gnssvel: true
gnssvelstd: [0.15, 0.15, 0.15]
zupt: true
nhc: true
nhcstd: [0.05, 0.05]
# Simulated GNSS outages (OB_GINS keys; off here): e.g. true, 243340, 20, 60 gives 8 outages of 20 s.
isuseoutage: false
outagetime: 243340.0
outagelen: 20.0
outageperiod: 60.0
