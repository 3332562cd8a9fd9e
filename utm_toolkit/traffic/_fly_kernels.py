"""numba kernels of the batched closed loop: the quadrotor model of ``dynamics/quad.py``
(same equations, ground contact included, fixed-step RK4 with the same substeps and the
quaternion re-normalised after each control period), the cascaded PID of
``control/pid.py`` (same loops, limits, anti-windup and mixer) and the follower's timed
reference, for many drones at once.

Parameter vectors (built by :mod:`.fly`):

``mp``: mass, Jx, Jy, Jz, kT, kM, rotor min, rotor max, motor tau, drag xy, drag z, g,
ground k, ground c, ground friction, ground spin damping.
``cp``: kp_pos (3), kp_vel (3), ki_vel (3), kd_vel (3), kp_att (3), kp_rate (3),
ki_rate (3), kd_rate (3), vel i limit, rate i limit, d_alpha, max speed, max climb,
max descent, tan(max tilt), max body rate, thrust min, thrust max, cos(yaw), sin(yaw).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .._numba import fork_safe_threading

fork_safe_threading()  # parallel kernels below: a fork-safe threading layer

# controller state columns
I_VEL, I_RATE, E_PREV, D_VEL, OM_PREV, D_RATE, HAVE_E, HAVE_OM = 0, 3, 6, 9, 12, 15, 18, 19
N_CTRL = 20


@njit(cache=True, inline="always")
def ode(x, u, w, mp, rxy, sg, out):
    """xdot of the quadrotor (dynamics/quad.py ``_ode_expr`` with ground=True)."""
    m = mp[0]
    Jx, Jy, Jz = mp[1], mp[2], mp[3]
    kT, kM = mp[4], mp[5]
    wmin, wmax, tau_m = mp[6], mp[7], mp[8]
    dxy, dz, g = mp[9], mp[10], mp[11]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    p_, q_, r_ = x[10], x[11], x[12]
    R00 = 1 - 2 * (qy * qy + qz * qz)
    R01 = 2 * (qx * qy - qw * qz)
    R02 = 2 * (qx * qz + qw * qy)
    R10 = 2 * (qx * qy + qw * qz)
    R11 = 1 - 2 * (qx * qx + qz * qz)
    R12 = 2 * (qy * qz - qw * qx)
    R20 = 2 * (qx * qz - qw * qy)
    R21 = 2 * (qy * qz + qw * qx)
    R22 = 1 - 2 * (qx * qx + qy * qy)
    T = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for i in range(4):
        r2 = x[13 + i] * x[13 + i]
        th = kT * r2
        T += th
        tx += rxy[i, 1] * th
        ty -= rxy[i, 0] * th
        tz += kM * sg[i] * r2
    ax_ = x[3] - w[0]
    ay_ = x[4] - w[1]
    az_ = x[5] - w[2]
    # air-relative velocity in the body frame: R^T (v - w), drag per body axis
    bx = R00 * ax_ + R10 * ay_ + R20 * az_
    by = R01 * ax_ + R11 * ay_ + R21 * az_
    bz = R02 * ax_ + R12 * ay_ + R22 * az_
    Dx = dxy * bx
    Dy = dxy * by
    Dz = dz * bz
    fx = R02 * T - (R00 * Dx + R01 * Dy + R02 * Dz)
    fy = R12 * T - (R10 * Dx + R11 * Dy + R12 * Dz)
    fz = R22 * T - (R20 * Dx + R21 * Dy + R22 * Dz) - m * g
    ex = 0.0
    ey = 0.0
    ez = 0.0
    if x[2] < 0.0:
        gz = m * (mp[12] * (-x[2]) - mp[13] * x[5])
        if gz < 0.0:
            gz = 0.0
        fx += -m * mp[14] * x[3]
        fy += -m * mp[14] * x[4]
        fz += gz
        ex = -mp[15] * p_
        ey = -mp[15] * q_
        ez = -mp[15] * r_
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    out[3] = fx / m
    out[4] = fy / m
    out[5] = fz / m
    out[6] = 0.5 * (-qx * p_ - qy * q_ - qz * r_)
    out[7] = 0.5 * (qw * p_ + qy * r_ - qz * q_)
    out[8] = 0.5 * (qw * q_ + qz * p_ - qx * r_)
    out[9] = 0.5 * (qw * r_ + qx * q_ - qy * p_)
    hx = Jx * p_
    hy = Jy * q_
    hz = Jz * r_
    out[10] = (tx - (q_ * hz - r_ * hy)) / Jx + ex
    out[11] = (ty - (r_ * hx - p_ * hz)) / Jy + ey
    out[12] = (tz - (p_ * hy - q_ * hx)) / Jz + ez
    for i in range(4):
        uc = min(max(u[i], wmin), wmax)
        out[13 + i] = (uc - x[13 + i]) / tau_m


@njit(cache=True)
def rk4_period(x, u, w, mp, rxy, sg, dt, nsub):
    """One control period: ``nsub`` RK4 substeps, then the quaternion re-normalised
    (``step_function(..., "rk4", ground=True)``). Returns the new state."""
    xk = x.copy()
    rk4_inplace(xk, u, w, mp, rxy, sg, dt, nsub, np.empty((5, 17)))
    return xk


@njit(cache=True)
def rk4_inplace(xk, u, w, mp, rxy, sg, dt, nsub, scratch):
    """:func:`rk4_period` on ``xk`` in place, with a (5, 17) scratch array."""
    h = dt / nsub
    k1 = scratch[0]
    k2 = scratch[1]
    k3 = scratch[2]
    k4 = scratch[3]
    xt = scratch[4]
    for _ in range(nsub):
        ode(xk, u, w, mp, rxy, sg, k1)
        for i in range(17):
            xt[i] = xk[i] + 0.5 * h * k1[i]
        ode(xt, u, w, mp, rxy, sg, k2)
        for i in range(17):
            xt[i] = xk[i] + 0.5 * h * k2[i]
        ode(xt, u, w, mp, rxy, sg, k3)
        for i in range(17):
            xt[i] = xk[i] + h * k3[i]
        ode(xt, u, w, mp, rxy, sg, k4)
        for i in range(17):
            xk[i] = xk[i] + (h / 6.0) * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
    n = math.sqrt(xk[6] ** 2 + xk[7] ** 2 + xk[8] ** 2 + xk[9] ** 2)
    for i in range(6, 10):
        xk[i] /= n


@njit(cache=True, inline="always")
def _rot_to_quat(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    tr = r00 + r11 + r22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


@njit(cache=True)
def pid_update(x, pr, vr, ar, st, integrate, cp, ainv, mp, dt, u):
    """Rotor commands ``u`` (4,) of the cascaded PID (control/pid.py ``update``); ``st``
    (N_CTRL,) is the controller's state, updated in place."""
    pid_inplace(x, pr, vr, ar, st, integrate, cp, ainv, mp, dt, u, np.empty((6, 4)))


@njit(cache=True)
def pid_inplace(x, pr, vr, ar, st, integrate, cp, ainv, mp, dt, u, scratch):
    """:func:`pid_update` with a (6, 4) scratch array."""
    m = mp[0]
    g = mp[11]
    kT = mp[4]
    Jx, Jy, Jz = mp[1], mp[2], mp[3]
    d_alpha = cp[26]
    vmax, climb, descent = cp[27], cp[28], cp[29]
    tan_tilt, mr, t_min, t_max = cp[30], cp[31], cp[32], cp[33]
    cyaw, syaw = cp[34], cp[35]
    D = (mp[9], mp[9], mp[10])
    v_sp = scratch[0]
    for i in range(3):
        v_sp[i] = vr[i] + cp[i] * (pr[i] - x[i])
    h = math.hypot(v_sp[0], v_sp[1])
    if h > vmax:
        v_sp[0] *= vmax / h
        v_sp[1] *= vmax / h
    v_sp[2] = min(max(v_sp[2], -descent), climb)
    e = scratch[1]
    for i in range(3):
        e[i] = v_sp[i] - x[3 + i]
    if st[HAVE_E] == 0.0:
        for i in range(3):
            st[E_PREV + i] = e[i]
        st[HAVE_E] = 1.0
    F = scratch[2]
    for i in range(3):
        st[D_VEL + i] += d_alpha * ((e[i] - st[E_PREV + i]) / dt - st[D_VEL + i])
        st[E_PREV + i] = e[i]
        a_sp = ar[i] + cp[3 + i] * e[i] + st[I_VEL + i] + cp[9 + i] * st[D_VEL + i]
        F[i] = m * (a_sp + (g if i == 2 else 0.0)) + D[i] * x[3 + i]
    F[2] = max(F[2], 0.1 * m * g)
    fh = math.hypot(F[0], F[1])
    fh_max = F[2] * tan_tilt
    sat_h = fh > fh_max
    if sat_h:
        F[0] *= fh_max / fh
        F[1] *= fh_max / fh
    t_total_max = 4.0 * t_max * 0.9
    fn = math.sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2])
    sat_z = fn > t_total_max
    if sat_z:
        for i in range(3):
            F[i] *= t_total_max / fn
    if integrate:
        lim = cp[24]
        for i in range(3):
            grow = cp[6 + i] * e[i] * dt
            if (sat_h and i < 2) or (sat_z and i == 2):
                grow = 0.0
            st[I_VEL + i] = min(max(st[I_VEL + i] + grow, -lim), lim)
    fn = math.sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2])
    zx, zy, zz = F[0] / fn, F[1] / fn, F[2] / fn
    yx, yy, yz = -zz * syaw, zz * cyaw, zx * syaw - zy * cyaw
    yn = math.sqrt(yx * yx + yy * yy + yz * yz)
    yx, yy, yz = yx / yn, yy / yn, yz / yn
    xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
    dw, dx, dy, dz = _rot_to_quat(xx, yx, zx, xy, yy, zy, xz, yz, zz)
    aw, ax, ay, az = x[6], -x[7], -x[8], -x[9]
    ew = aw * dw - ax * dx - ay * dy - az * dz
    ex = aw * dx + ax * dw + ay * dz - az * dy
    ey = aw * dy - ax * dz + ay * dw + az * dx
    ez = aw * dz + ax * dy - ay * dx + az * dw
    if ew < 0:
        ex, ey, ez = -ex, -ey, -ez
    om_sp = scratch[3]
    qe = (ex, ey, ez)
    for i in range(3):
        om_sp[i] = min(max(2.0 * cp[12 + i] * qe[i], -mr), mr)
    if st[HAVE_OM] == 0.0:
        for i in range(3):
            st[OM_PREV + i] = x[10 + i]
        st[HAVE_OM] = 1.0
    alpha = scratch[4]
    for i in range(3):
        om = x[10 + i]
        st[D_RATE + i] += d_alpha * ((om - st[OM_PREV + i]) / dt - st[D_RATE + i])
        st[OM_PREV + i] = om
        er = om_sp[i] - om
        if integrate:
            lim = cp[25]
            st[I_RATE + i] = min(max(st[I_RATE + i] + cp[18 + i] * er * dt, -lim), lim)
        alpha[i] = cp[15 + i] * er + st[I_RATE + i] - cp[21 + i] * st[D_RATE + i]
    p_, q_, r_ = x[10], x[11], x[12]
    hx, hy, hz = Jx * p_, Jy * q_, Jz * r_
    tx = Jx * alpha[0] + (q_ * hz - r_ * hy)
    ty = Jy * alpha[1] + (r_ * hx - p_ * hz)
    tz = Jz * alpha[2] + (p_ * hy - q_ * hx)
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    bz0 = 2 * (qx * qz + qw * qy)
    bz1 = 2 * (qy * qz - qw * qx)
    bz2 = 1 - 2 * (qx * qx + qy * qy)
    T = F[0] * bz0 + F[1] * bz1 + F[2] * bz2
    T = max(T, 4.0 * t_min)
    thr = scratch[5]
    for i in range(4):
        thr[i] = ainv[i, 0] * T + ainv[i, 1] * tx + ainv[i, 2] * ty + ainv[i, 3] * tz
    hi = max(max(thr[0], thr[1]), max(thr[2], thr[3]))
    lo = min(min(thr[0], thr[1]), min(thr[2], thr[3]))
    if hi > t_max:
        sh = min(hi - t_max, max(lo - t_min, 0.0))
        for i in range(4):
            thr[i] -= sh
    elif lo < t_min:
        sh = min(t_min - lo, max(t_max - hi, 0.0))
        for i in range(4):
            thr[i] += sh
    for i in range(4):
        u[i] = math.sqrt(min(max(thr[i], t_min), t_max) / kT)


@njit(cache=True)
def reference(t, lt0, lD, lv, la, lpo, lnp, pts, cum, l0, l1, ptr, out_p, out_v, out_a):
    """The follower's reference at plan time ``t`` for a drone whose legs are
    ``l0..l1-1`` (start times ``lt0``, durations ``lD``, peak speeds ``lv``, accelerations
    ``la``, points ``pts[lpo[i]:lpo[i] + lnp[i]]`` with arc lengths ``cum``): at rest at
    the start before the first leg, at a leg's end between legs (RouteReference.sample
    semantics). ``ptr`` is the first leg that may still be running; returns its update."""
    while ptr < l1 - 1 and t >= lt0[ptr] + lD[ptr]:
        ptr += 1
    for k in range(3):
        out_v[k] = 0.0
        out_a[k] = 0.0
    i = ptr
    if t < lt0[i]:
        # before this leg: at the end of the previous one, or at the start
        j = lpo[i] if i == l0 else lpo[i - 1] + lnp[i - 1] - 1
        for k in range(3):
            out_p[k] = pts[j, k]
        return ptr
    if t >= lt0[i] + lD[i]:
        j = lpo[i] + lnp[i] - 1
        for k in range(3):
            out_p[k] = pts[j, k]
        return ptr
    tau = t - lt0[i]
    a = la[i]
    v = lv[i]
    Dd = lD[i]
    t_acc = v / a
    t_dec = Dd - t_acc
    o = lpo[i]
    n = lnp[i]
    L = cum[o + n - 1]
    if tau < t_acc:
        s = 0.5 * a * tau * tau
        sd = a * tau
        sdd = a
    elif tau < t_dec:
        s = 0.5 * a * t_acc * t_acc + v * (tau - t_acc)
        sd = v
        sdd = 0.0
    else:
        s = L - 0.5 * a * (Dd - tau) ** 2
        sd = a * (Dd - tau)
        sdd = -a
    s = min(max(s, 0.0), L)
    # searchsorted(cum, s, 'right') - 1, clipped to [0, n - 2]
    k = 0
    while k < n - 2 and cum[o + k + 1] <= s:
        k += 1
    seg_len = cum[o + k + 1] - cum[o + k]
    for c in range(3):
        d = (pts[o + k + 1, c] - pts[o + k, c]) / seg_len
        out_p[c] = pts[o + k, c] + d * (s - cum[o + k])
        out_v[c] = d * sd
        out_a[c] = d * sdd
    return ptr


@njit(cache=True, inline="always")
def _mix(z):  # pragma: no cover - compiled
    """splitmix64's finaliser (uint64 -> uint64)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def normal(seed, d, k, c):  # pragma: no cover - compiled
    """A standard normal number from the counter (seed, drone, step, component): the same
    for the same counter whatever the threads, so a seeded flight repeats exactly."""
    a = _mix(np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15)
             + np.uint64(d) * np.uint64(0xD1B54A32D192ED03)
             + np.uint64(k) * np.uint64(0x8CB92BA72F3D8DD7) + np.uint64(c))
    b = _mix(a + np.uint64(0x632BE59BD9B4E019))
    u1 = (float(a >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16  # 2**-53
    u2 = float(b >> np.uint64(11)) * 1.1102230246251565e-16
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, parallel=True)
def fly_chunk(active, k0, k1, t0, dt, nsub, mp, rxy, sg, cp, ainv, wind, gust, phi, noise,
              seed, G, X, S, status, kstart, land_after, lptr,
              dlo, dhi, lt0, lD, lv, la, lpo, lnp, pts, cum,
              roff, rt, rxyz, rptr, dep, arr,
              dev_h, dev_v, dev_sq, dev_n,
              tol, last_t, last_p, prev_t, prev_p, prev_v, amax, out_n, out_t, out_p,
              t_end):  # pragma: no cover - compiled
    """Advance every drone of ``active`` over global steps ``k0..k1-1`` (time ``t0 + k dt``).

    Per drone d: state ``X[d]`` (17,), controller state ``S[d]``, gust state ``G[d]`` (3,),
    ``status[d]`` (0 waiting, 1 flying, 2 landed, 3 timeout, 4 diverged), its first step
    ``kstart[d]``, the reference end ``land_after[d]`` (s), its legs ``dlo[d]..dhi[d]``, its
    4D rows ``roff[d]..roff[d+1]`` (deviation from the plan between ``dep[d]`` and
    ``arr[d]``). The wind is ``wind`` plus a first-order Gauss-Markov gust (``G``: factor
    ``phi`` per step, stationary deviations ``gust`` (3,)); the controller sees the state
    with white noise of deviations ``noise`` (position, velocity), both drawn from counters
    of ``seed``.

    Airborne states are recorded as rows where straight lines between rows stay within
    ``tol`` m of every simulated state: a row is kept once ``2 a T^2 / 8`` would exceed
    ``tol``, ``a`` the largest acceleration since the last row and ``T`` the time since it
    (the chord error of a path bounded by ``a``; twice, for the finite differences); and at
    the departure, the touchdown and every 2 s. Row ``q`` of the chunk for the ``q``-th
    active drone goes to ``out_t[q, :out_n[q]]``, ``out_p[q, :out_n[q]]``.
    """
    for q in prange(active.shape[0]):
        d = active[q]
        out_n[q] = 0
        u = np.empty(4)
        pr = np.empty(3)
        vr = np.empty(3)
        ar = np.empty(3)
        rk = np.empty((5, 17))
        ps = np.empty((6, 4))
        w = np.empty(3)
        xm = np.empty(17)
        x = X[d].copy()
        st = S[d]
        g = G[d]
        noisy = noise[0] > 0.0 or noise[1] > 0.0
        gusty = gust[0] > 0.0 or gust[2] > 0.0
        for k in range(max(k0, kstart[d]), k1):
            if status[d] >= 2:
                break
            status[d] = 1
            t = t0 + k * dt
            speed = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
            airborne = t >= dep[d]
            done = t >= land_after[d] and x[2] < 0.05 and speed < 0.2
            if airborne:
                # the recorded rows: keep the previous state once the chord would stray
                if math.isnan(last_t[d]):
                    last_t[d] = t
                    j = out_n[q]
                    out_t[q, j] = t
                    for c in range(3):
                        out_p[q, j, c] = x[c]
                        last_p[d, c] = x[c]
                    out_n[q] += 1
                    amax[d] = 0.0
                else:
                    acc = 0.0
                    for c in range(3):
                        dv = (x[3 + c] - prev_v[d, c]) / dt
                        acc += dv * dv
                    acc = math.sqrt(acc)
                    a = max(amax[d], acc)
                    T = t - last_t[d]
                    if (2.0 * a * T * T / 8.0 > tol or T > 2.0) and prev_t[d] > last_t[d]:
                        j = out_n[q]
                        out_t[q, j] = prev_t[d]
                        for c in range(3):
                            out_p[q, j, c] = prev_p[d, c]
                            last_p[d, c] = prev_p[d, c]
                        out_n[q] += 1
                        last_t[d] = prev_t[d]
                        a = acc
                    amax[d] = a
                prev_t[d] = t
                for c in range(3):
                    prev_p[d, c] = x[c]
                    prev_v[d, c] = x[3 + c]
            if done or t > land_after[d] + 30.0:
                status[d] = 2 if done else 3
                t_end[d] = t
                if airborne and prev_t[d] > last_t[d]:
                    j = out_n[q]
                    out_t[q, j] = t
                    for c in range(3):
                        out_p[q, j, c] = x[c]
                    out_n[q] += 1
                    last_t[d] = t
                break
            if dep[d] <= t <= arr[d]:
                r = rptr[d]
                while r < roff[d + 1] - 2 and rt[r + 1] <= t:
                    r += 1
                rptr[d] = r
                f = (t - rt[r]) / (rt[r + 1] - rt[r]) if rt[r + 1] > rt[r] else 0.0
                f = min(max(f, 0.0), 1.0)
                dx = x[0] - (rxyz[r, 0] + f * (rxyz[r + 1, 0] - rxyz[r, 0]))
                dy = x[1] - (rxyz[r, 1] + f * (rxyz[r + 1, 1] - rxyz[r, 1]))
                dzz = abs(x[2] - (rxyz[r, 2] + f * (rxyz[r + 1, 2] - rxyz[r, 2])))
                dh = math.sqrt(dx * dx + dy * dy)
                dev_h[d] = max(dev_h[d], dh)
                dev_v[d] = max(dev_v[d], dzz)
                dev_sq[d] += dh * dh + dzz * dzz
                dev_n[d] += 1
            lptr[d] = reference(t, lt0, lD, lv, la, lpo, lnp, pts, cum, dlo[d], dhi[d],
                                lptr[d], pr, vr, ar)
            if noisy:
                for c in range(17):
                    xm[c] = x[c]
                for c in range(3):
                    xm[c] += noise[0] * normal(seed, d, k, c)
                    xm[3 + c] += noise[1] * normal(seed, d, k, 3 + c)
                pid_inplace(xm, pr, vr, ar, st, not (x[2] < 0.01), cp, ainv, mp, dt, u, ps)
            else:
                pid_inplace(x, pr, vr, ar, st, not (x[2] < 0.01), cp, ainv, mp, dt, u, ps)
            if gusty:
                s1 = math.sqrt(max(1.0 - phi * phi, 0.0))
                for c in range(3):
                    g[c] = phi * g[c] + gust[c] * s1 * normal(seed, d, k, 6 + c)
                    w[c] = wind[c] + g[c]
            else:
                for c in range(3):
                    w[c] = wind[c]
            rk4_inplace(x, u, w, mp, rxy, sg, dt, nsub, rk)
            ok = True
            for c in range(17):
                if not math.isfinite(x[c]):
                    ok = False
            if not ok:
                status[d] = 4
                t_end[d] = t
                break
        X[d] = x
