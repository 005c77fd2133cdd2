"""Phi (eqs. 18-20) and P (eq. 11) on the packed structure: the cone blocks in Pauli coordinates, the
active torque residuals, the value, the gradient and the cluster Hessian blocks (Newton's, and the
P-metric that phase I and the flow's stopping measure use)."""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel


@kernel
def fill_blocks(J, tau_e, tau_L, tau_H, lim, cl, kblk, r0):
    """``K_C`` blocks of every cluster from J, and ``r0`` of every active constraint (eqs. 9-10)."""
    act_joint, act_sign = lim.act_joint, lim.act_sign
    cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr = cl.cl_ptr, cl.cl_rows, cl.con_ptr, cl.cl_cons, cl.kb_ptr
    for k in range(act_joint.size):
        j = act_joint[k]
        r0[k] = tau_e[j] - tau_L[j] if act_sign[k] > 0 else tau_H[j] - tau_e[j]
    for C in range(cl_ptr.size - 1):
        r_lo, r_hi = cl_ptr[C], cl_ptr[C + 1]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        off = kb_ptr[C]
        for a in range(r_hi - r_lo):
            row = cl_rows[r_lo + a]
            for b in range(a_C):
                k = cl_cons[k_lo + b]
                kblk[off + a * a_C + b] = act_sign[k] * J[row, act_joint[k]]


@kernel
def coords(c, cones, p):
    """Pauli coordinates ``p (n, 4)`` of the cone blocks F_i(c_i) (eqs. 7-8)."""
    pidx, pscale = cones.pidx, cones.pscale
    for i in range(pidx.shape[0]):
        for s in range(4):
            k = pidx[i, s]
            p[i, s] = pscale[i, s] * c[k] if k >= 0 else 0.0


@kernel
def residuals(c, r0, kblk, cl, t):
    """Active torque residuals ``t = K^T c + r0`` (eq. 10), cluster by cluster (``t`` may be ``r0``)."""
    cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr = cl.cl_ptr, cl.cl_rows, cl.con_ptr, cl.cl_cons, cl.kb_ptr
    for k in range(t.size):  # a loop, not ``t[:] = r0``: see :func:`.linalg.copy_into`
        t[k] = r0[k]
    for C in range(cl_ptr.size - 1):
        r_lo, r_hi = cl_ptr[C], cl_ptr[C + 1]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        off = kb_ptr[C]
        for a in range(r_hi - r_lo):
            ca = c[cl_rows[r_lo + a]]
            for b in range(a_C):
                t[cl_cons[k_lo + b]] += kblk[off + a * a_C + b] * ca


@kernel
def k_times(v, kblk, cl, out):
    """``out += K v`` for a vector v over the active constraints."""
    cl_ptr, cl_rows, con_ptr, cl_cons, kb_ptr = cl.cl_ptr, cl.cl_rows, cl.con_ptr, cl.cl_cons, cl.kb_ptr
    for C in range(cl_ptr.size - 1):
        r_lo, r_hi = cl_ptr[C], cl_ptr[C + 1]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        off = kb_ptr[C]
        for a in range(r_hi - r_lo):
            acc = 0.0
            for b in range(a_C):
                acc += kblk[off + a * a_C + b] * v[cl_cons[k_lo + b]]
            out[cl_rows[r_lo + a]] += acc


@kernel
def interior(p, t):
    """Whether P > 0: every cone strictly (z > |u|) and every active residual > 0 (eq. 11)."""
    for i in range(p.shape[0]):
        z = p[i, 0]
        if not (z > 0.0 and z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2) > 0.0):
            return False
    for k in range(t.size):
        if not t[k] > 0.0:
            return False
    return True


@kernel
def lambda_min(p, t):
    """Smallest eigenvalue of P: ``min(z_i - |u_i|, t_k)`` (mixed units, N and N m)."""
    lam = np.inf
    for i in range(p.shape[0]):
        lam = min(lam, p[i, 0] - math.sqrt(p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2))
    for k in range(t.size):
        lam = min(lam, t[k])
    return lam


@kernel
def value(p, t, cones, lim):
    """``Phi = sum 2 w_pf z + 2 w_b z / det + sum w_pt t + wr / t`` (eqs. 18-20); inf outside."""
    w_pf, w_b, w_pt, wr = cones.w_pf, cones.w_b, lim.w_pt, lim.wr
    phi = 0.0
    for i in range(p.shape[0]):
        z = p[i, 0]
        d = z * z - (p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2)
        if not (z > 0.0 and d > 0.0):
            return np.inf
        phi += 2.0 * w_pf[i] * z + 2.0 * w_b[i] * z / d
    for k in range(t.size):
        if not t[k] > 0.0:
            return np.inf
        phi += w_pt[k] * t[k] + wr[k] / t[k]
    return phi


@kernel
def gradient(p, t, cones, lim, kblk, cl, coef, g):
    """``grad_c Phi`` (nm,) at an interior point; ``coef`` (n_act,) is workspace (``w_pt - wr / t^2`` on
    return)."""
    pidx, pscale, w_pf, w_b, w_pt, wr = cones.pidx, cones.pscale, cones.w_pf, cones.w_b, lim.w_pt, lim.wr
    g[:] = 0.0
    for i in range(p.shape[0]):
        z = p[i, 0]
        s = p[i, 1] ** 2 + p[i, 2] ** 2 + p[i, 3] ** 2
        d = z * z - s
        d2 = d * d
        gz = 2.0 * w_pf[i] - 2.0 * w_b[i] * (z * z + s) / d2
        gu = 4.0 * w_b[i] * z / d2
        g[pidx[i, 0]] += pscale[i, 0] * gz
        for sl in range(1, 4):
            k = pidx[i, sl]
            if k >= 0:
                g[k] += pscale[i, sl] * gu * p[i, sl]
    for k in range(t.size):
        coef[k] = w_pt[k] - wr[k] / (t[k] * t[k])
    k_times(coef, kblk, cl, g)


@kernel
def assemble(mode, p, t, shift, cones, lim, kblk, cl, hbuf):
    """Cluster Hessian blocks into ``hbuf`` at an interior point (of ``P - shift I``).

    mode 0: the Hessian of Phi: per cone block (Pauli coordinates, ``w = w_b``) ``H_zz = 4 w z (z^2 +
    3 s) / d^3``, ``H_zu = -4 w (3 z^2 + s) u / d^3``, ``H_uu = 4 w z (I / d^2 + 4 u u^T / d^3)``, and
    ``K diag(2 wr / t^3) K^T``.
    mode 1: the P-metric (Hessian of ``-log det P``) at ``P - shift I``: ``4 v v^T / d^2 - diag(2, -2,
    -2, -2) / d`` with ``v = (z - shift, -u)``, and ``K diag(1 / (t - shift)^2) K^T``.
    """
    pscale, w_b, wr = cones.pscale, cones.w_b, lim.wr
    ct_cluster, ct_local = cl.ct_cluster, cl.ct_local
    cl_ptr, con_ptr, cl_cons, kb_ptr, hb_ptr = cl.cl_ptr, cl.con_ptr, cl.cl_cons, cl.kb_ptr, cl.hb_ptr
    hbuf[:] = 0.0
    Hp = np.empty((4, 4))
    for i in range(p.shape[0]):
        z = p[i, 0] - shift
        u1, u2, u3 = p[i, 1], p[i, 2], p[i, 3]
        s = u1 * u1 + u2 * u2 + u3 * u3
        d = z * z - s
        if mode == 0:
            w = w_b[i]
            d3 = d * d * d
            Hp[0, 0] = 4.0 * w * z * (z * z + 3.0 * s) / d3
            hzu = -4.0 * w * (3.0 * z * z + s) / d3
            Hp[0, 1] = Hp[1, 0] = hzu * u1
            Hp[0, 2] = Hp[2, 0] = hzu * u2
            Hp[0, 3] = Hp[3, 0] = hzu * u3
            a = 4.0 * w * z / (d * d)
            bb = 16.0 * w * z / d3
            u = (u1, u2, u3)
            for r in range(3):
                for q in range(3):
                    Hp[r + 1, q + 1] = bb * u[r] * u[q]
                Hp[r + 1, r + 1] += a
        else:
            v = (z, -u1, -u2, -u3)
            dd = d * d
            for r in range(4):
                for q in range(4):
                    Hp[r, q] = 4.0 * v[r] * v[q] / dd
            Hp[0, 0] -= 2.0 / d
            for r in range(1, 4):
                Hp[r, r] += 2.0 / d
        C = ct_cluster[i]
        m = cl_ptr[C + 1] - cl_ptr[C]
        off = hb_ptr[C]
        for r in range(4):
            lr = ct_local[i, r]
            if lr < 0:
                continue
            for q in range(4):
                lq = ct_local[i, q]
                if lq < 0:
                    continue
                hbuf[off + lr * m + lq] += pscale[i, r] * pscale[i, q] * Hp[r, q]
    for C in range(cl_ptr.size - 1):
        m = cl_ptr[C + 1] - cl_ptr[C]
        k_lo, k_hi = con_ptr[C], con_ptr[C + 1]
        a_C = k_hi - k_lo
        koff = kb_ptr[C]
        off = hb_ptr[C]
        for b in range(a_C):
            k = cl_cons[k_lo + b]
            tk = t[k] - shift
            D = 2.0 * wr[k] / (tk * tk * tk) if mode == 0 else 1.0 / (tk * tk)
            for r in range(m):
                kr = kblk[koff + r * a_C + b] * D
                if kr == 0.0:
                    continue
                for q in range(m):
                    hbuf[off + r * m + q] += kr * kblk[koff + q * a_C + b]
