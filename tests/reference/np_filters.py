"""Independent NumPy reference implementation of nonlinear Gaussian filters.

Written from the equations only (test oracle; does not use the library under test).

Model:  x_k = f(x_{k-1}, w, u_k),  w ~ N(0, Q) (dim q, non-additive)
        z_k = h(x_k) + v,          v ~ N(0, R) (dim m)
f(x, w, u) and h(x) act on single 1-D arrays.  Jacobians are supplied by the caller:
F_fn(x, u) = df/dx, G_fn(x, u) = df/dw (both at w = 0), H_fn(x) = dh/dx.

Unit point rules  (d -> (X (N, d), wm (N,), wc (N,))), for N(0, I_d):
    cubature_points(d)                          third-degree spherical-radial, 2d points
    unscented_points(d, alpha=1.0, beta=0.0, kappa=0.0)   scaled UT, 2d+1 points
    cubature5_points(d)                         fifth-degree spherical-radial, 2d^2+1 points
A `rule` argument below is any callable d -> (X, wm, wc), e.g. cubature_points or
functools.partial(unscented_points, alpha=.., beta=.., kappa=..).
Points for N(m, P) are m + L xi with L = lower Cholesky factor of P.

Moments:
    moments(points, fn, mean, cov) -> (E[fn(x)], Cov[fn(x)], Cov[x, fn(x)])
        points = (X, wm, wc) unit rule output of dimension len(mean).

Single steps (predict with u, then update with z unless z is None); each returns
(m_new, P_new, loglik_increment) with loglik_increment = log N(z; z_hat, S), 0.0 if z is None:
    kf_step(m, P, z, u, A, B, Qx, H, R)                 exact linear KF; B may be None
    ekf_step(m, P, z, u, f, h, Q, R, F_fn, G_fn, H_fn)  extended KF
    sigma_step(m, P, z, u, rule, f, h, Q, R, G_fn)      plain sigma-point (points in n dims,
                                                         + G Q G^T, fresh points for update)
    aug_sigma_step(m, P, z, u, rule, f, h, Q, R)        augmented (n+q dims, reuse Y_i)

Drivers (loop k = 0..T-1: predict with us[k], then update with zs[k] if has_z[k]; m0, P0 is
the prior BEFORE the first predict).  zs: (T, m) array (rows with has_z False are ignored),
us: (T, ...) array/sequence or None (then u=None is passed to f / F_fn / G_fn),
has_z: (T,) bool.  Each returns (means (T, n), covs (T, n, n), total_loglik float):
    run_kf(A, Qx, H, R, m0, P0, zs, has_z, B=None, us=None)
    run_ekf(f, h, Q, R, F_fn, G_fn, H_fn, m0, P0, zs, us, has_z)
    run_sigma(rule, augmented, f, h, Q, R, G_fn, m0, P0, zs, us, has_z)   G_fn unused (may be
        None) when augmented is True
"""

import math

import numpy as np

# --------------------------------------------------------------------------- point rules


def cubature_points(d):
    """Third-degree spherical-radial rule: sqrt(d) * [I; -I], weights 1/(2d)."""
    eye = np.eye(d)
    X = math.sqrt(d) * np.vstack([eye, -eye])
    w = np.full(2 * d, 1.0 / (2 * d))
    return X, w, w.copy()


def unscented_points(d, alpha=1.0, beta=0.0, kappa=0.0):
    """Scaled unscented transform (Van der Merwe); rows: 0, +c e_i, -c e_i, c = sqrt(d+lam)."""
    lam = alpha**2 * (d + kappa) - d
    c = math.sqrt(d + lam)
    eye = np.eye(d)
    X = np.vstack([np.zeros((1, d)), c * eye, -c * eye])
    wm = np.full(2 * d + 1, 1.0 / (2 * (d + lam)))
    wc = wm.copy()
    wm[0] = lam / (d + lam)
    wc[0] = wm[0] + (1.0 - alpha**2 + beta)
    return X, wm, wc


def cubature5_points(d):
    """Fifth-degree spherical-radial rule with 2d^2+1 points (wm = wc).

    Rows: origin; sqrt(d+2) (+e_i) then (-e_i); then for each k<l the four points
    sqrt(d+2) * {+(e_k+e_l), -(e_k+e_l), +(e_k-e_l), -(e_k-e_l)} / sqrt(2).
    """
    r = math.sqrt(d + 2.0)
    eye = np.eye(d)
    rows = [np.zeros(d)]
    weights = [2.0 / (d + 2.0)]
    for sign in (1.0, -1.0):
        for i in range(d):
            rows.append(sign * r * eye[i])
            weights.append((4.0 - d) / (2.0 * (d + 2.0) ** 2))
    for k in range(d):
        for j in range(k + 1, d):
            for v in (eye[k] + eye[j], eye[k] - eye[j]):
                for sign in (1.0, -1.0):
                    rows.append(sign * r * v / math.sqrt(2.0))
                    weights.append(1.0 / (d + 2.0) ** 2)
    X = np.array(rows).reshape(len(rows), d)
    w = np.array(weights)
    return X, w, w.copy()


def sigma_points(points, mean, cov):
    """Map unit points xi (rows) to N(mean, cov): mean + L xi, L = lower Cholesky(cov)."""
    X, _, _ = points
    L = np.linalg.cholesky(np.asarray(cov, dtype=float))
    return np.asarray(mean, dtype=float)[None, :] + X @ L.T


def _weighted_stats(Ys, wm, wc):
    """Weighted mean and covariance of the rows of Ys."""
    y_mean = wm @ Ys
    dY = Ys - y_mean
    return y_mean, (wc[:, None] * dY).T @ dY


def moments(points, fn, mean, cov):
    """(E[fn(x)], Cov[fn(x)], Cov[x, fn(x)]) for x ~ N(mean, cov) by the given unit rule.

    Cov[x, fn] is taken about the exact mean `mean` (identical when the rule's wm sum to 1
    and are symmetric, which holds for all rules here)."""
    _, wm, wc = points
    Xs = sigma_points(points, mean, cov)
    Ys = np.array([np.atleast_1d(fn(x)) for x in Xs], dtype=float)
    y_mean, y_cov = _weighted_stats(Ys, wm, wc)
    cross = (wc[:, None] * (Xs - np.asarray(mean, dtype=float))).T @ (Ys - y_mean)
    return y_mean, y_cov, cross


# --------------------------------------------------------------------------- update / steps


def _log_normal(nu, S):
    """log N(nu; 0, S)."""
    _, logdet = np.linalg.slogdet(S)
    return -0.5 * (nu @ np.linalg.solve(S, nu) + logdet + nu.shape[0] * math.log(2 * math.pi))


def _gain_update(m_pred, P_pred, z, z_hat, S, Pxz):
    """K = Pxz S^-1, m = m- + K (z - z_hat), P = P- - K S K^T, ll = log N(z; z_hat, S)."""
    nu = np.asarray(z, dtype=float) - z_hat
    K = np.linalg.solve(S.T, Pxz.T).T  # Pxz @ inv(S)
    return m_pred + K @ nu, P_pred - K @ S @ K.T, float(_log_normal(nu, S))


def kf_step(m, P, z, u, A, B, Qx, H, R):
    """Exact linear Kalman filter step: m- = A m (+ B u), P- = A P A^T + Qx, then update."""
    m = A @ m + (B @ u if B is not None else 0.0)
    P = A @ P @ A.T + Qx
    if z is None:
        return m, P, 0.0
    S = H @ P @ H.T + R
    return _gain_update(m, P, z, H @ m, S, P @ H.T)


def ekf_step(m, P, z, u, f, h, Q, R, F_fn, G_fn, H_fn):
    """EKF: m- = f(m, 0, u), P- = F P F^T + G Q G^T (F, G at (m, u)); update with H_fn(m-)."""
    q = Q.shape[0]
    F, G = F_fn(m, u), G_fn(m, u)
    m_pred = np.asarray(f(m, np.zeros(q), u), dtype=float)
    P_pred = F @ P @ F.T + G @ Q @ G.T
    if z is None:
        return m_pred, P_pred, 0.0
    H = H_fn(m_pred)
    S = H @ P_pred @ H.T + R
    return _gain_update(m_pred, P_pred, z, np.asarray(h(m_pred), dtype=float), S, P_pred @ H.T)


def sigma_step(m, P, z, u, rule, f, h, Q, R, G_fn):
    """Plain (non-augmented) sigma-point step.

    Predict: points of N(m, P) in n dims, Y_i = f(X_i, 0, u), P- = sum wc dY dY^T + G Q G^T,
    G = G_fn(m, u) at the previous mean.  Update: FRESH points of N(m-, P-), Z_i = h(X_i).
    """
    n, q = m.shape[0], Q.shape[0]
    w0 = np.zeros(q)
    pts = rule(n)
    m_pred, P_pred, _ = moments(pts, lambda x: f(x, w0, u), m, P)
    G = G_fn(m, u)
    P_pred = P_pred + G @ Q @ G.T
    if z is None:
        return m_pred, P_pred, 0.0
    z_hat, S, Pxz = moments(pts, h, m_pred, P_pred)
    return _gain_update(m_pred, P_pred, z, z_hat, S + R, Pxz)


def aug_sigma_step(m, P, z, u, rule, f, h, Q, R):
    """Augmented sigma-point step (Wang, Lv, Wu 2016, Eqs. 26-35).

    One point set of N([m; 0], blkdiag(P, Q)) in n+q dims; Y_i = f(x_i, w_i, u); m-, P- are
    the weighted moments of Y_i (no added Q).  Update REUSES Y_i: Z_i = h(Y_i),
    Pxz = sum wc (Y_i - m-)(Z_i - z_hat)^T.
    """
    n, q = m.shape[0], Q.shape[0]
    _, wm, wc = pts = rule(n + q)
    mean_a = np.concatenate([m, np.zeros(q)])
    cov_a = np.block([[P, np.zeros((n, q))], [np.zeros((q, n)), Q]])
    Xa = sigma_points(pts, mean_a, cov_a)
    Ys = np.array([np.atleast_1d(f(xa[:n], xa[n:], u)) for xa in Xa], dtype=float)
    m_pred, P_pred = _weighted_stats(Ys, wm, wc)
    if z is None:
        return m_pred, P_pred, 0.0
    Zs = np.array([np.atleast_1d(h(y)) for y in Ys], dtype=float)
    z_hat, S = _weighted_stats(Zs, wm, wc)
    Pxz = (wc[:, None] * (Ys - m_pred)).T @ (Zs - z_hat)
    return _gain_update(m_pred, P_pred, z, z_hat, S + R, Pxz)


# --------------------------------------------------------------------------- drivers


def _run(step, m0, P0, zs, us, has_z):
    """Generic loop: step(m, P, z_or_None, u) -> (m, P, ll)."""
    m, P = np.asarray(m0, dtype=float), np.asarray(P0, dtype=float)
    T = len(has_z)
    means, covs, total = [], [], 0.0
    for k in range(T):
        u = None if us is None else us[k]
        z = zs[k] if bool(has_z[k]) else None
        m, P, ll = step(m, P, z, u)
        means.append(m)
        covs.append(P)
        total += ll
    return np.array(means), np.array(covs), total


def run_kf(A, Qx, H, R, m0, P0, zs, has_z, B=None, us=None):
    """Exact linear KF over a sequence; see module docstring."""
    return _run(lambda m, P, z, u: kf_step(m, P, z, u, A, B, Qx, H, R), m0, P0, zs, us, has_z)


def run_ekf(f, h, Q, R, F_fn, G_fn, H_fn, m0, P0, zs, us, has_z):
    """EKF over a sequence; see module docstring."""
    return _run(lambda m, P, z, u: ekf_step(m, P, z, u, f, h, Q, R, F_fn, G_fn, H_fn), m0, P0, zs, us, has_z)


def run_sigma(rule, augmented, f, h, Q, R, G_fn, m0, P0, zs, us, has_z):
    """Sigma-point filter over a sequence (augmented or plain); see module docstring."""
    if augmented:
        step = lambda m, P, z, u: aug_sigma_step(m, P, z, u, rule, f, h, Q, R)  # noqa: E731
    else:
        step = lambda m, P, z, u: sigma_step(m, P, z, u, rule, f, h, Q, R, G_fn)  # noqa: E731
    return _run(step, m0, P0, zs, us, has_z)
