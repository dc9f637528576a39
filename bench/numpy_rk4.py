"""Vectorised numpy RK4 of pantoscope's nonlinear pantograph model: the reference point of
`pantoscope bench` (issue 3 asks the CPU backend for >= 50x this).

Reads a batch exported by `pantoscope bench` (JSON: per-variant A_k, A_c, m_g, m_h, g, h and
scalars), integrates every variant at once with fixed-step RK4 (contact on/off and beta on
compression evaluated per stage, no switch location: a generous baseline), and prints
`variant_steps_per_s <rate>`.
"""
import json
import sys
import time

import numpy as np


def main(path, steps, dt):
    b = json.load(open(path))
    sysm = b["systems"]
    idx = np.array([v["sys"] for v in b["variants"]])
    ak = np.array([s["ak"] for s in sysm])[idx]
    ac = np.array([s["ac"] for s in sysm])[idx]
    mg = np.array([s["mg"] for s in sysm])[idx]
    mh = np.array([s["mh"] for s in sysm])[idx]
    g = np.array([s["g"] for s in sysm])[idx]
    h = np.array([s["h"] for s in sysm])[idx]
    var = b["variants"]
    col = lambda k: np.array([v[k] for v in var])
    alpha, beta, f0, y0 = col("alpha"), col("beta"), col("f0"), col("y0")
    vb, mu, eps = col("v_base"), col("mu_abs"), col("v_eps")
    # pantoscope integrates deviations from the static state; numpy integrates q itself.
    q = np.array([v["q_static"] for v in var]) + np.array([v["q0"] for v in var])
    qd = np.array([v["qd0"] for v in var])

    def rhs(q, qd):
        y = y0 + np.einsum("ij,ij->i", g, q)
        yd = np.einsum("ij,ij->i", g, qd)
        hv = vb + np.einsum("ij,ij->i", h, qd)
        fc = np.where(y > 0, alpha * y + beta * np.maximum(yd, 0), 0.0)
        fx = -mu * fc * hv / np.sqrt(hv * hv + eps * eps)
        qdd = ((f0 - fc)[:, None] * mg + fx[:, None] * mh
               - np.einsum("ijk,ik->ij", ak, q) - np.einsum("ijk,ik->ij", ac, qd))
        return qd, qdd

    t = time.perf_counter()
    for _ in range(steps):
        k1 = rhs(q, qd)
        k2 = rhs(q + 0.5 * dt * k1[0], qd + 0.5 * dt * k1[1])
        k3 = rhs(q + 0.5 * dt * k2[0], qd + 0.5 * dt * k2[1])
        k4 = rhs(q + dt * k3[0], qd + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    el = time.perf_counter() - t
    assert np.all(np.isfinite(q))
    print(f"variant_steps_per_s {len(var) * steps / el:.6e}")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]))
