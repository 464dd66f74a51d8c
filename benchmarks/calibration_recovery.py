"""Recovery figures of poise.calibrate on seeded simulated data (not a test; issue 4).

Run: ``python benchmarks/calibration_recovery.py`` (about 10 s).
Prints, per procedure, the max |error| over SEEDS seeds (and the stated tolerance).
"""

from dataclasses import replace

import numpy as np

from poise.calibrate import (
    accel_minmax,
    align_from_gravity,
    align_from_motion,
    allan_coefficients,
    allan_deviation,
    calibrate_accel_ellipsoid,
    calibrate_mag_ellipsoid,
    detect_static,
    gyro_bias_from_rest,
    gyro_scale_from_rotation,
    sharpness_regression,
)
from poise.conventions import GRAVITY
from poise.rotation import quat_conjugate, quat_multiply, quaternion_from_euler
from poise.sensors import (
    RigidBodyMotion,
    TriadErrorModel,
    apply_triad_errors,
    concatenate_motions,
    consumer_mems_imu,
    oscillation,
    simulate_imu,
    six_face_rotation,
    smooth_turn,
    sphere_tumble,
    static_poses,
    thesis_accel_table,
    thesis_prototype_imu,
)

FS, SEEDS = 100.0, 10
mpu = consumer_mems_imu()
ang_true = np.array(
    [mpu.acc.misalignment[1, 0], mpu.acc.misalignment[2, 0], mpu.acc.misalignment[2, 1]]
)


def rq(n, seed):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def report(name, errs, unit, tol):
    e = np.abs(np.array(errs))
    print(f"{name:<55} median {np.median(e):.3g}  max {e.max():.3g} {unit}  (tolerance {tol})")


b, s, m = [], [], []
for k in range(SEEDS):
    mo, _ = static_poses(rq(24, k), 2.0, 1.0, FS)
    r = simulate_imu(mo, mpu, seed=k)
    c = calibrate_accel_ellipsoid(detect_static(r.gyr, r.acc, FS).means(r.acc))
    b += list(c.bias - mpu.acc.bias)
    s += list(c.scale / mpu.acc.scale - 1)
    m += list(np.rad2deg(c.misalignment_angles - ang_true))
report("acc ellipsoid, 24 static poses (MPU): bias", b, "m/s²", 0.01)
report("acc ellipsoid, 24 static poses (MPU): scale", np.array(s) * 100, "%", 0.2)
report("acc ellipsoid, 24 static poses (MPU): misalignment", m, "°", 0.1)

b, s, m, hi = [], [], [], []
for k in range(SEEDS):
    r = simulate_imu(sphere_tumble(90.0, FS), mpu, seed=k)
    c = calibrate_accel_ellipsoid(r.acc)
    b += list(c.bias - mpu.acc.bias)
    s += list(c.scale / mpu.acc.scale - 1)
    m += list(np.rad2deg(c.misalignment_angles - ang_true))
    mc = calibrate_mag_ellipsoid(r.mag, field_strength=49.0)
    hi += list((mc.hard_iron - mpu.mag.bias) / 49.0 * 100)
report("acc ellipsoid, 90 s tumble (MPU): bias", b, "m/s²", 0.01)
report("acc ellipsoid, 90 s tumble (MPU): scale", np.array(s) * 100, "%", 0.2)
report("acc ellipsoid, 90 s tumble (MPU): misalignment", m, "°", 0.1)
report("mag hard iron, 90 s tumble (MPU), % of 49 µT field", hi, "%", 0.5)

for which in (1, 2):
    sc, bi = thesis_accel_table(which)
    z, ss = [], []
    for k in range(SEEDS):
        r = simulate_imu(
            six_face_rotation(FS, np.deg2rad(5.0)), thesis_prototype_imu(which), seed=k
        )
        c = accel_minmax(r.acc)
        z += list(c.zero_state_error - bi)
        ss += list(c.scale - sc)
    report(f"min/max, thesis acc {which}, 5°/s tumble: zero-state error", z, "m/s²", 0.01)
    report(f"min/max, thesis acc {which}, 5°/s tumble: scale", ss, "", 0.001)
print(c.format_table("Acc 2 (last seed)"))

gb, gv, ga, gs = [], [], [], []
q0 = np.array([1.0, 0, 0, 0])
for k in range(SEEDS):
    t = smooth_turn(q0, [0, 1, 0], np.pi / 2, 3.0, FS)
    mo = concatenate_motions(
        [RigidBodyMotion.static(q0, 30.0, FS), t, RigidBodyMotion.static(t.q[-1], 5.0, FS)], FS
    )
    r = simulate_imu(mo, thesis_prototype_imu(1), seed=k)
    st = detect_static(r.gyr, r.acc, FS)
    g = gyro_bias_from_rest(r.gyr, st.mask)
    sc = gyro_scale_from_rotation(
        r.gyr[st.segments[0][1] : st.segments[-1][0]], 1 / FS, np.pi / 2, bias=g.bias
    )
    gb.append(np.rad2deg(g.bias[1]) + 1.764)
    gv.append(np.rad2deg(g.std[1]) ** 2 / 0.1166 - 1)
    ga.append(np.rad2deg(sc.measured[0, 1]) - 91.5)
    gs.append(sc.scale[1] - 91.5 / 90)
report("gyro bias y (thesis, 30 s rest)", gb, "°/s", 0.015)
report("gyro variance y (thesis) relative", np.array(gv) * 100, "%", 10)
report("gyro 90° turn integrated vs 91.5°", ga, "°", "4σ≈0.26")
report("gyro scale vs 1.0167", gs, "", "4σ/90≈0.003")

arw, krw = [], []
for k in range(SEEDS):
    r = simulate_imu(RigidBodyMotion.static(q0, 600.0, FS), mpu, seed=k)
    ad = allan_deviation(r.gyr, FS)
    arw += [allan_coefficients(ad, i).random_walk / mpu.gyr.noise_density[i] - 1 for i in range(3)]
report("Allan ARW, MPU gyro 600 s, relative", np.array(arw) * 100, "%", 10)
nd, kk = np.deg2rad(0.005), np.deg2rad(0.0005)
for k in range(4):
    y = apply_triad_errors(
        np.zeros((300_000, 3)),
        TriadErrorModel(noise_density=nd, bias_random_walk=kk),
        FS,
        np.random.default_rng(k),
    )
    ad = allan_deviation(y, FS)
    krw += [allan_coefficients(ad, i).rate_random_walk / kk - 1 for i in range(3)]
report("Allan RRW K, 3000 s, relative", np.array(krw) * 100, "%", 35)

D = 1 / (GRAVITY * np.pi / 180) ** 2
sl, ic = [], []
imu = thesis_prototype_imu(1)
gcal = np.linalg.inv(imu.gyr.matrix)
for k in range(SEEDS):
    rest = simulate_imu(RigidBodyMotion.static(q0, 20.0, FS), imu, seed=1000 + k)
    nv = gyro_bias_from_rest(rest.gyr @ gcal.T).variance
    e, g = [], []
    for j, f in enumerate((0.15, 0.3, 0.45, 0.6, 0.75, 0.9)):
        r = simulate_imu(oscillation(q0, [0, 1, 0], 0.5, f, 40.0, FS), imu, seed=100 * k + j)
        e.append(r.acc - (r.acc_true @ imu.acc.matrix.T + imu.acc.bias))
        g.append(r.gyr @ gcal.T)
    smd = sharpness_regression(e, g, 1 / FS, gyro_noise_var=nv)
    sl.append(smd.slope * D / 0.078 - 1)
    ic.append(smd.intercept * D / 0.1442 - 1)
report("sharpness slope (5.3) relative", np.array(sl) * 100, "%", 10)
report("sharpness intercept (5.3) relative", np.array(ic) * 100, "%", 10)

QA = quaternion_from_euler(np.deg2rad([10.0, -5.0, 3.0]), "ZYX")
QB = quaternion_from_euler(np.deg2rad([95.0, 4.0, 178.0]), "ZYX")
QAB = quat_multiply(quat_conjugate(QA), QB)
base = consumer_mems_imu(with_errors=False)
A, B = (
    replace(base, q_mount=QA, lever_arm=np.array([0.05, 0, 0.02])),
    replace(base, q_mount=QB, lever_arm=np.array([-0.08, 0.03, 0])),
)
poses = quaternion_from_euler(
    np.deg2rad([[0, 0, 0], [0, 40, 0], [0, 0, 50], [30, -35, 20], [0, 80, 0], [0, 0, -70]]), "ZYX"
)
eg, em = [], []
for k in range(SEEDS):
    mo, _ = static_poses(poses, 3.0, 2.0, FS)
    ra, rb = simulate_imu(mo, A, seed=2 * k), simulate_imu(mo, B, seed=2 * k + 1)
    d = quat_multiply(
        quat_conjugate(QAB), align_from_gravity(ra.acc, rb.acc, FS, gyr_a=ra.gyr).q_ab
    )
    eg.append(np.rad2deg(2 * np.arccos(min(1, abs(d[0])))))
    mo = sphere_tumble(30.0, FS)
    ra, rb = simulate_imu(mo, A, seed=2 * k), simulate_imu(mo, B, seed=2 * k + 1)
    d = quat_multiply(quat_conjugate(QAB), align_from_motion(ra.gyr, rb.gyr).q_ab)
    em.append(np.rad2deg(2 * np.arccos(min(1, abs(d[0])))))
report("alignment from gravity (6 poses, 3 s)", eg, "°", 0.1)
report("alignment from motion (30 s tumble)", em, "°", 0.1)
