"""Small, obviously-correct NumPy reference for the cg native core (brute force over all nodes)."""
import math

import numpy as np
from scipy.special import erf


def kernel_norm(name, w, rc):
    c = rc / w
    A = (2 * math.pi * w * w) ** 1.5 * (math.erf(c / math.sqrt(2)) - math.sqrt(2 / math.pi) * c * math.exp(-c * c / 2))
    if name == "gaussian":
        return 1 / A, 0.0
    if name == "shifted_gaussian":
        s = math.exp(-c * c / 2)
        return 1 / (A - s * 4 / 3 * math.pi * rc ** 3), s
    if name == "lucy":
        return 105 / (16 * math.pi * rc ** 3), 0.0
    raise ValueError(name)


def phi(name, w, rc, d2):
    d2 = np.asarray(d2, float)
    n, s = kernel_norm(name, w, rc)
    if name == "lucy":
        q = np.sqrt(d2) / rc
        v = n * (1 + 3 * q) * (1 - q) ** 3
    else:
        v = n * (np.exp(-d2 / (2 * w * w)) - s)
    return np.where(d2 < rc * rc, v, 0.0)


def psi(name, w, rc, a, b, x):
    """Closed-form line integral int_0^1 phi(x - a - s (b - a)) ds (clip the segment to the cutoff
    sphere around x, then integrate along the line)."""
    a, b, x = (np.asarray(v, float) for v in (a, b, x))
    e = b - a
    B = np.linalg.norm(e)
    p = x - a
    if B == 0:
        return phi(name, w, rc, (p * p).sum(-1))
    u = p @ e / B
    t2 = np.maximum((p * p).sum(-1) - u * u, 0.0)
    q = np.sqrt(np.maximum(rc * rc - t2, 0.0))
    x0 = np.maximum(-u, -q)
    x1 = np.minimum(B - u, q)
    ok = (t2 < rc * rc) & (x1 > x0)
    n, s = kernel_norm(name, w, rc)
    if name == "lucy":
        def F(xx):
            S = np.sqrt(t2 + xx * xx)
            t = np.sqrt(t2)
            with np.errstate(divide="ignore", invalid="ignore"):
                ash = np.where(t > 0, np.arcsinh(xx / np.where(t > 0, t, 1.0)), 0.0)
            i2 = (t2 * xx + xx ** 3 / 3) / rc ** 2
            i3 = (xx * (2 * xx * xx + 5 * t2) * S / 8 + 3 * t2 * t2 / 8 * ash) / rc ** 3
            i4 = (t2 * t2 * xx + 2 * t2 * xx ** 3 / 3 + xx ** 5 / 5) / rc ** 4
            return n * (xx - 6 * i2 + 8 * i3 - 3 * i4)
        val = (F(x1) - F(x0)) / B
    else:
        k = 1 / math.sqrt(2 * w * w)
        val = n * np.exp(-t2 / (2 * w * w)) * w * math.sqrt(math.pi / 2) / B * (erf(x1 * k) - erf(x0 * k))
        val = val - n * s * (x1 - x0) / B
    return np.where(ok, val, 0.0)


def cart_nodes(lower, upper, shape):
    h = (np.asarray(upper, float) - np.asarray(lower, float)) / np.asarray(shape)
    ax = [lower[i] + (np.arange(shape[i]) + 0.5) * h[i] for i in range(3)]
    X = np.stack(np.meshgrid(*ax, indexing="ij"), -1)
    return X, h


def cart_fields(name, w, rc, lower, upper, shape, pos, vel, m, vol, ori=None, segs=None, walls=None):
    """Brute-force Cartesian fields: density, packing, momentum, orientation, kinetic stress (centred),
    contact stress (segments (a, b, f): f (x) (a - b) psi_ab), wall force density."""
    X, h = cart_nodes(lower, upper, shape)
    out = {}
    W = np.stack([phi(name, w, rc, ((X - p) ** 2).sum(-1)) for p in pos])  # (N, nx, ny, nz)
    rho = np.einsum("i,i...->...", m, W)
    out["density"] = rho
    out["packing_fraction"] = np.einsum("i,i...->...", vol, W)
    P = np.einsum("i,ia,i...->...a", m, vel, W)
    out["momentum"] = P
    mask = rho > 0
    V = np.zeros_like(P)
    V[mask] = P[mask] / rho[mask, None]
    out["velocity"] = V
    if ori is not None:
        l = ori / np.linalg.norm(ori, axis=1, keepdims=True)
        On = np.einsum("i,ia,ib,i...->...ab", m, l, l, W)
        O = np.zeros_like(On)
        O[mask] = On[mask] / rho[mask, None, None]
        out["orientation"] = O
    dv = vel[:, None, None, None, :] - V[None]
    out["kinetic_stress"] = np.einsum("i,i...a,i...b,i...->...ab", m, dv, dv, W)
    sc = np.zeros(tuple(shape) + (3, 3))
    if segs is not None:
        for a, b, f in segs:
            ps = psi(name, w, rc, a, b, X)
            sc += ps[..., None, None] * np.outer(f, np.asarray(a) - np.asarray(b))
    out["contact_stress"] = sc
    t = np.zeros(tuple(shape) + (3,))
    if walls is not None:
        for c, f in walls:
            t += phi(name, w, rc, ((X - c) ** 2).sum(-1))[..., None] * f
    out["wall_force_density"] = t
    return out


def rz_kernel_moments(name, w, rc, r, z, xi, ntheta):
    """(1/2pi) int phi cos^k(theta - alpha_i) dtheta, k = 0, 1, 2, at nodes (r, z) for a point xi.
    theta_c <= 60 deg (tc = sin(theta_c/2) <= 1/2): Gauss-Legendre in u, t = sin(theta/2) = tc u, i.e.
    (2 tc/pi) int_0^1 phi(A0 + (rc^2 - A0) u^2) cos^k / sqrt(1 - tc^2 u^2) du with cos = 1 - 2 tc^2 u^2;
    otherwise Gauss-Legendre in theta over [0, theta_c] (the same rules as the core, written directly)."""
    ri = math.hypot(xi[0], xi[1])
    gx, gw = np.polynomial.legendre.leggauss(ntheta)
    R, Z = np.meshgrid(r, z, indexing="ij")
    A0 = (R - ri) ** 2 + (Z - xi[2]) ** 2
    two = 2 * R * ri
    with np.errstate(divide="ignore", invalid="ignore"):
        kap = np.where(two > 0, 1 - (rc * rc - A0) / np.where(two > 0, two, 1), -2.0)
        tc2 = np.where(two > 0, (rc * rc - A0) / (2 * np.where(two > 0, two, 1)), 2.0)
    thc = np.where(kap > -1, np.arccos(np.clip(kap, -1, 1)), np.pi)
    # theta rule
    th = 0.5 * thc[..., None] * (1 + gx)
    ct = np.cos(th)
    f = gw * phi(name, w, rc, A0[..., None] + two[..., None] * (1 - ct))
    fac = 0.5 * thc / np.pi
    Mt = [fac * f.sum(-1), fac * (f * ct).sum(-1), fac * (f * ct * ct).sum(-1)]
    # u rule
    u = 0.5 * (1 + gx)
    uw = 0.5 * gw
    tcu = np.clip(tc2, 0, 0.25)[..., None] * u * u
    cu = 1 - 2 * tcu
    fu = uw * phi(name, w, rc, A0[..., None] + (rc * rc - A0)[..., None] * u * u) / np.sqrt(1 - tcu)
    facu = 2 * np.sqrt(np.clip(tc2, 0, 0.25)) / np.pi
    Mu = [facu * fu.sum(-1), facu * (fu * cu).sum(-1), facu * (fu * cu * cu).sum(-1)]
    use_u = tc2 <= 0.25
    inside = A0 < rc * rc
    return [np.where(inside, np.where(use_u, a, b), 0.0) for a, b in zip(Mu, Mt)]


def local_frame(xi):
    ri = math.hypot(xi[0], xi[1])
    ca, sa = (xi[0] / ri, xi[1] / ri) if ri > 0 else (1.0, 0.0)
    return np.array([[ca, sa, 0.0], [-sa, ca, 0.0], [0.0, 0.0, 1.0]])


def rz_deposit(name, w, rc, r, z, xi, vec=None, ten=None, ntheta=16):
    """Azimuthal averages for one point: scalar weight M0, vector (cyl) and tensor (cyl) averages,
    computed as <R(theta) T' R(theta)^T> with the symmetric kernel moments (odd moments vanish)."""
    M0, M1, M2 = rz_kernel_moments(name, w, rc, r, z, xi, ntheta)
    Rl = local_frame(xi)
    res = {"s": M0}
    if vec is not None:
        v = Rl @ vec
        res["v"] = np.stack([M1 * v[0], M1 * v[1], M0 * v[2]], -1)
    if ten is not None:
        T = Rl @ ten @ Rl.T
        S2 = M0 - M2
        out = np.zeros(M0.shape + (3, 3))
        out[..., 0, 0] = M2 * T[0, 0] + S2 * T[1, 1]
        out[..., 1, 1] = S2 * T[0, 0] + M2 * T[1, 1]
        out[..., 0, 1] = M2 * T[0, 1] - S2 * T[1, 0]
        out[..., 1, 0] = M2 * T[1, 0] - S2 * T[0, 1]
        out[..., 0, 2] = M1 * T[0, 2]
        out[..., 1, 2] = M1 * T[1, 2]
        out[..., 2, 0] = M1 * T[2, 0]
        out[..., 2, 1] = M1 * T[2, 1]
        out[..., 2, 2] = M0 * T[2, 2]
        res["t"] = out
    return res


def segment_points(w, a, b, points_per_width=1.5):
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = np.linalg.norm(b - a)
    n = min(64, max(2, int(math.ceil(points_per_width * L / w)) + 1))
    x, wt = np.polynomial.legendre.leggauss(n)
    s = 0.5 * (1 + x)
    return [(a + si * (b - a), 0.5 * wi) for si, wi in zip(s, wt)]


def random_system(rng, n=12, nc=10, box=1.0, cp_noise=0.1):
    """A random problem for the path and oracle comparisons: ``n`` grains in the cube [-box, box]^3 (positions,
    velocities, masses, volumes, orientations) and ``nc`` pair contacts (i ≠ j, forces, contact points near the
    pairs' midpoints, scattered by ``cp_noise``)."""
    pos = rng.uniform(-box, box, (n, 3))
    vel = rng.normal(size=(n, 3))
    m = rng.uniform(0.5, 2.0, n)
    vol = rng.uniform(0.1, 0.3, n)
    ori = rng.normal(size=(n, 3))
    i = rng.integers(0, n, nc)
    j = (i + 1 + rng.integers(0, n - 1, nc)) % n
    f = rng.normal(size=(nc, 3))
    cp = 0.5 * (pos[i] + pos[j]) + cp_noise * rng.normal(size=(nc, 3))
    return pos, vel, m, vol, ori, i, j, f, cp
