"""The vortex model marched in time on measured states: no periodic assumption.

:func:`npam_ros.models.vortex.simulate` marches a whole motion it knows in
advance.  :class:`VortexMarcher` is the same model fed one state at a time
— ``(t̂, ĥ, ḣ, θ, θ̇)`` as a wing's sensors measure them, at any (even
uneven) interval — so it follows a motion that changes every stroke.  Each
:meth:`VortexMarcher.step`:

1. convects the free vortices over the interval since the previous step with
   the velocity they had there (explicit Euler, as ``simulate``), freezes
   those beyond ``far_wake`` and, with ``max_vortices``, the oldest ones
   past that count (a frozen vortex keeps its circulation, impulse and
   angular impulse and moves with U∞: a bounded wake); with
   ``merge_distance`` D it amalgamates neighbours of the old wake
   (:func:`merge_allowed`);
2. solves the sheet, the new trailing-edge vortex and, past the critical
   LESP, the new leading-edge vortex (Ramesh et al. 2014; module doc of
   :mod:`npam_ros.models.vortex` for every equation);
3. records the fluid impulse ``Σ Γ (z, −x)`` and angular impulse of all the
   vorticity, and returns the force and pitching moment as their causal
   time derivative: the second-order backward difference (Fornberg 1988)
   over the last three steps, exact for a quadratic impulse history — no
   delay, where the first-order difference lags half a step — plus the
   friction, the lost suction and the thickness force of the step.

:class:`CompiledMarcher` runs the same step as one compiled function (numba,
imported only when it is first used): the estimator's path; equal to
:class:`VortexMarcher` to round-off.
Units: nondimensional with c, U∞ and ρ (``F̂ = F/(ρU∞²c)``,
``M̂ = M/(ρU∞²c²)``, nose up > 0).
"""

from __future__ import annotations

import math
import time
from typing import Optional, Tuple

import numpy as np

from npam_ros.core.validation import check_finite, check_range
from npam_ros.models import vortex
from npam_ros.models.jit import compiled
from npam_ros.models.vortex import (blob_velocity, bound_impulse, bound_moments,
                                    fourier_coefficients, friction_force, LAMB_OSEEN, N_THETA,
                                    node_circulations, relaxed_sheet, shed, thickness_force,
                                    VortexParams, XI)


def warm_up() -> float:
    """Compile the step, or load it from the cache, now; the seconds it took (0 if done).

    The first compilation is slow; afterwards numba loads the cached
    machine code.  The estimator calls this before it subscribes and before
    it adopts a configuration with the marched path, so the first wrench is
    never delayed by it.
    """
    if _WARM:
        return 0.0
    t0 = time.perf_counter()
    marcher = CompiledMarcher(VortexParams(thickness=0.12), dt=0.04)
    for i in range(3):
        marcher.step(0.04 * i, 0.0, 0.1, 0.1, 0.0)
    _WARM.append(time.perf_counter() - t0)
    return _WARM[0]


_WARM: list = []


def merge_allowed(x_a: float, x_b: float, g_a: float, g_b: float, n_a: float, n_b: float,
                  distance: float) -> bool:
    """Whether two successive vortices shed from the same edge are amalgamated.

    Vortex amalgamation of the far wake (Spalart 1988): two neighbours of
    the same sign merge into one at their circulation-weighted centroid (Γ
    and the impulse Σ Γ r kept exactly) when both lie more than ``1 + D``
    chords downstream of the pitch axis (x [c], body frame) and they stand
    for at most ``1 + ⌊(x − 1)/D⌋`` shed vortices together (``n_a + n_b``,
    x the nearer one's): the spacing of the wake's vortices grows linearly
    downstream and their number only logarithmically with the wake's length.
    """
    x = min(x_a, x_b) - 1.0
    return x > distance and g_a * g_b > 0.0 and n_a + n_b <= 1.0 + math.floor(x / distance)


def _check_bounds(max_vortices, merge_distance):
    """``max_vortices`` after checking it and ``merge_distance`` [c] (one-line errors)."""
    if max_vortices is not None:
        check_range('max_vortices', max_vortices, 4, 1e6)
    if merge_distance is not None:
        check_range('merge_distance (c)', merge_distance, 0.0, 100.0, low_open=True)
    return max_vortices


class VortexMarcher:
    """The vortex model advanced one measured state at a time (see the module docstring).

    Parameters
    ----------
    params: the model's :class:`~npam_ros.models.vortex.VortexParams`
        (``lesp_crit``, ``friction``, ``suction``, ``reynolds``, ``core``,
        ``far_wake``, ``diffusion``, ``kutta``, ``lesp_local``, ``thickness``;
        ``steps_per_period`` and ``periods`` do not apply).
    pivot: pitch axis x_p [c from the leading edge].
    beta: stroke-plane tilt β [rad].
    dt: the nominal step Δt̂ [c/U∞] that sets the vortex core ``core · dt``.
    max_vortices: the free vortices that induce velocity at most (the oldest
        beyond it are frozen); ``None``: only ``far_wake`` bounds the wake.
    merge_distance: D [c] of the wake's amalgamation (:func:`merge_allowed`);
        ``None``: no merging.
    """

    def __init__(self, params: VortexParams, pivot: float = 0.25, beta: float = 0.0,
                 dt: float = 0.04, max_vortices: Optional[int] = None, capacity: int = 4096,
                 merge_distance: Optional[float] = None):
        """Start with a plate at rest in a fluid at rest (no vortices)."""
        self.params = params
        self.pivot = check_range('pivot x_p (fraction of chord)', pivot, 0.0, 1.0)
        self.beta = check_finite('beta [rad]', beta)
        self.delta = params.core * check_range('dt (nominal step, c/U inf)', dt, 0.0, None,
                                               low_open=True)
        self.max_vortices = _check_bounds(max_vortices, merge_distance)
        self.merge_distance = merge_distance
        self._velocity = blob_velocity
        self._grow = LAMB_OSEEN * params.diffusion / params.reynolds
        self._ep = complex(math.sin(beta), math.cos(beta))
        cap = int(capacity)
        self.pos = np.zeros(cap, dtype=complex)
        self.gam = np.zeros(cap)
        self.from_le = np.zeros(cap, dtype=bool)
        self.born = np.zeros(cap)
        self.count = np.ones(cap)
        self.nv = 0
        self.frozen_g, self.frozen_imp = 0.0, np.zeros(2)
        self.frozen_s1, self.frozen_s2 = 0j, 0.0
        self._last_tev = self._last_lev = None
        self._vel: Optional[np.ndarray] = None       # the free vortices' velocity at t_prev
        self._hist: list = []                        # (t, imp, s1, s2) of the last 3 steps
        self.t: Optional[float] = None
        self.a0 = 0.0
        self.lev = False

    # ------------------------------------------------------------------ wake
    def _cores(self, t: float, n: int):
        if not self._grow:
            return self.delta
        return np.sqrt(self.delta * self.delta + self._grow * (t - self.born[:n]))

    def _freeze(self, mask: np.ndarray, t: float) -> None:
        """Freeze the vortices in ``mask``: they keep Γ and impulse and move with U∞."""
        nv = self.nv
        gf, pf = self.gam[:nv][mask], self.pos[:nv][mask]
        self.frozen_g += float(gf.sum())
        self.frozen_imp += [float(gf @ pf.imag), -float(gf @ pf.real)]
        pff = pf - t                                  # at rest in the fluid frame
        self.frozen_s1 += complex(gf @ pff)
        self.frozen_s2 += 0.5 * float(gf @ (pff.real * pff.real + pff.imag * pff.imag))
        keep = ~mask
        k = int(keep.sum())
        for arr in (self.pos, self.gam, self.from_le, self.born, self.count):
            arr[:k] = arr[:nv][keep]
        self.nv = k

    def _merge(self) -> None:
        """Amalgamate old wake neighbours (:func:`merge_allowed`), keeping the impulse."""
        pos, gam, le, born, cnt = self.pos, self.gam, self.from_le, self.born, self.count
        last = [-1, -1]                 # the newest kept vortex of each edge so far
        k = 0
        for j in range(self.nv):
            edge = int(le[j])
            i = last[edge]
            if i >= 0 and merge_allowed(pos[i].real, pos[j].real, gam[i], gam[j], cnt[i],
                                        cnt[j], self.merge_distance):
                g = gam[i] + gam[j]
                self.frozen_s2 += 0.5 * gam[i] * gam[j] / g * abs(pos[i] - pos[j]) ** 2
                pos[i] = (gam[i] * pos[i] + gam[j] * pos[j]) / g
                gam[i], cnt[i], born[i] = g, cnt[i] + cnt[j], born[j]
                continue
            pos[k], gam[k], le[k], born[k], cnt[k] = pos[j], gam[j], le[j], born[j], cnt[j]
            last[edge] = k
            k += 1
        self.nv = k

    def _grow_capacity(self) -> None:
        for name in ('pos', 'gam', 'from_le', 'born', 'count'):
            arr = getattr(self, name)
            setattr(self, name, np.concatenate([arr, np.ones_like(arr)]))

    def _convect(self, t: float) -> None:
        dt = t - self.t
        nv = self.nv
        if self._vel is not None and nv:
            self.pos[:nv] += dt * self._vel
        self.frozen_imp[1] -= self.frozen_g * dt          # far vortices move with U∞
        far = self.pos[:nv].real > self.params.far_wake
        if far.any():
            self._freeze(far, t)
        if self.max_vortices is not None and self.nv > self.max_vortices:
            old = np.zeros(self.nv, dtype=bool)
            old[:self.nv - self.max_vortices] = True      # the oldest ones
            self._freeze(old, t)
        if self.merge_distance:
            self._merge()

    # ------------------------------------------------------------------ step
    def step(self, t: float, h: float, hdot: float, theta: float,
             thetadot: float) -> Tuple[float, float, float]:
        """Advance to time ``t`` with the state ``(ĥ, ḣ, θ, θ̇)``; ``(F̂x, F̂z, M̂)`` at ``t``.

        The first two steps return the quasi-steady start (their impulse
        history is too short for a derivative: zeros).  Times must increase.
        """
        prm, pivot, ep = self.params, self.pivot, self._ep
        if self.t is not None:
            if not t > self.t:
                raise ValueError(f't = {t!r} is invalid: allowed > the previous step '
                                 f'{self.t!r} (c/U inf)')
            self._convect(t)
        if self.nv + 2 > self.pos.size:
            self._grow_capacity()
        delta = self.delta
        e_t = complex(math.cos(theta), -math.sin(theta))
        e_n = complex(math.sin(theta), math.cos(theta))
        r_piv = h * ep
        r_le, r_te = r_piv - pivot * e_t, r_piv + (1.0 - pivot) * e_t
        w_kin = (math.sin(theta) - hdot * math.cos(theta - self.beta)) + thetadot * (XI - pivot)
        nodes = r_le + XI * e_t
        v_te = 1.0 - (hdot * ep - (1.0 - pivot) * thetadot * e_n)
        v_le = 1.0 - (hdot * ep + pivot * thetadot * e_n)
        dt_nom = delta / prm.core
        p_tev = (r_te + 0.5 * dt_nom * v_te if self._last_tev is None
                 else r_te + (self._last_tev - r_te) / 3.0)
        p_lev = (r_le + 0.5 * dt_nom * v_le if self._last_lev is None
                 else r_le + (self._last_lev - r_le) / 3.0)
        nv = self.nv
        pos, gam = self.pos[:nv], self.gam[:nv]
        cores = self._cores(t, nv)
        u = self._velocity(nodes, pos, gam, cores)
        unit = self._velocity(nodes, np.array([p_tev, p_lev]), np.eye(2), delta)
        proj = np.column_stack([(u * e_n.conjugate()).real + w_kin,
                                (unit * e_n.conjugate()).real])
        a_all = relaxed_sheet(fourier_coefficients(proj), prm.kutta)
        a, g_tev, g_lev = shed(a_all, float(gam.sum()) + self.frozen_g, v_le, prm)
        self.a0 = float(a[0])
        self.pos[nv], self.gam[nv], self.from_le[nv], self.born[nv] = p_tev, g_tev, False, t
        self.count[nv] = 1.0
        nv += 1
        self._last_tev = p_tev
        self.lev = g_lev != 0.0
        if self.lev:
            self.pos[nv], self.gam[nv], self.from_le[nv], self.born[nv] = p_lev, g_lev, True, t
            self.count[nv] = 1.0
            nv += 1
            self._last_lev = p_lev
        else:
            self._last_lev = None
        self.nv = nv
        p, g = self.pos[:nv], self.gam[:nv]
        imp = (bound_impulse(a, np.array([r_le.real, r_le.imag]), np.array([e_t.real, e_t.imag]))
               + [float(g @ p.imag), -float(g @ p.real)] + self.frozen_imp)
        pf, le = p - t, r_le - t
        gb, m1, m2 = bound_moments(a)
        s1 = complex(g @ pf) + gb * le + m1 * e_t + self.frozen_s1
        s2 = (0.5 * float(g @ (pf.real * pf.real + pf.imag * pf.imag))
              + 0.5 * (gb * abs(le) ** 2 + 2.0 * m1 * (le * e_t.conjugate()).real + m2)
              + self.frozen_s2)
        # the velocity the free vortices convect with until the next step
        cores = (np.concatenate([self._cores(t, nv) * np.ones(nv), np.full(N_THETA, delta)])
                 if self._grow else delta)
        vel = 1.0 + self._velocity(p, np.concatenate([p, nodes]),
                                   np.concatenate([g, node_circulations(a)]), cores)
        f_thick = 0.0
        if prm.thickness:
            uz = self._velocity(nodes, p, np.column_stack([g, g * vel.real, g * vel.imag]),
                                cores[:nv] if np.ndim(cores) else cores)
            f_thick = thickness_force(uz[:, 0], uz[:, 1].real + uz[:, 2].imag, a, e_t, e_n,
                                      hdot * ep - (XI - pivot) * thetadot * e_n,
                                      prm.thickness)
        self._vel = vel
        self.t = t
        self._hist = (self._hist + [(t, imp, s1, s2)])[-3:]
        self.impulse, self.angular = imp, (s1, s2)
        """The step's impulse ``Σ Γ (z, −x)`` and fluid-frame ``(Σ Γ r', ½ Σ Γ |r'|²)``."""
        return self._outputs(theta, thetadot, hdot, e_t, f_thick, r_piv - t)

    def _outputs(self, theta, thetadot, hdot, e_t, f_thick, o) -> Tuple[float, float, float]:
        """Force and moment at the newest step from the impulse history (see module doc)."""
        if len(self._hist) < 3:
            self.extra = (0.0, 0.0)
            return 0.0, 0.0, 0.0
        (t0, i0, a0, b0), (t1, i1, a1, b1), (t2, i2, a2, b2) = self._hist
        h1, h2 = t1 - t0, t2 - t1       # 3-point backward derivative at t2, uneven steps
        c0 = h2 / (h1 * (h1 + h2))
        c1 = -(h1 + h2) / (h1 * h2)
        c2 = (h1 + 2.0 * h2) / (h2 * (h1 + h2))
        force = c0 * i0 + c1 * i1 + c2 * i2
        ds1 = c0 * a0 + c1 * a1 + c2 * a2
        ds2 = c0 * b0 + c1 * b1 + c2 * b2
        moment = ds2 - (ds1 * o.conjugate()).real
        prm = self.params
        v_mid = 1.0 - (hdot * self._ep - (0.5 - self.pivot) * thetadot
                       * complex(math.sin(theta), math.cos(theta)))
        vt = (v_mid * e_t.conjugate()).real
        fr = friction_force(np.array([vt]), np.array([[e_t.real, e_t.imag]]), prm)[0]
        lost = (1.0 - prm.suction) * math.pi * self.a0 * self.a0
        self.extra = (fr[0] + (lost + f_thick) * e_t.real, fr[1] + (lost + f_thick) * e_t.imag)
        """Friction, lost suction and thickness force of the step (in the returned force)."""
        return (float(force[0] + self.extra[0]), float(force[1] + self.extra[1]),
                float(moment))


# --------------------------------------------------------------------------- compiled step

_TABLES = (XI, vortex._COS, vortex._SIN, np.cos(vortex._TH), np.sin(vortex._TH),
           vortex._LE_SHAPE, vortex._TE_SHAPE, vortex._SLOPE_WEIGHTS, vortex._DTH)
"""Node positions, Fourier bases, sheet shapes and slope weights of the compiled step."""


def _march_step(st, px, pz, gam, born, vx, vz, edge, cnt, kf, hist, t, h, hdot, theta,
                thetadot, prm, xi, cosm, sinm, cos_th, sin_th, le_shape, te_shape, slope, dth):
    """One step of :class:`CompiledMarcher` (the same algorithm as :meth:`VortexMarcher.step`).

    ``st``: scalar state [nv, t_prev, frozen_g, frozen_ix, frozen_iz, frozen_s1x,
    frozen_s1z, frozen_s2, has_tev, tev_x, tev_z, has_lev, lev_x, lev_z, n_hist, a0,
    lev, extra_x, extra_z]; ``edge`` 1 for a leading-edge vortex, ``cnt`` the shed
    vortices each stands for; ``kf`` (N_THETA, ≥ nv + 2) work space of the node-vortex
    kernel; ``hist``: (3, 6) rows (t, ix, iz, s1x, s1z, s2);
    ``prm``: [pivot, beta, delta, lesp_crit, lesp_local, kutta, friction, reynolds,
    suction, thickness, far_wake, max_vortices, core, merge_distance (0: none)];
    returns (fx, fz, m).
    """
    pivot, beta, delta = prm[0], prm[1], prm[2]
    nv = int(st[0])
    # 1. convect with the velocity of the previous step, freeze the far / oldest vortices
    if st[1] == st[1]:                       # not NaN: there was a previous step
        dt = t - st[1]
        for j in range(nv):
            px[j] += dt * vx[j]
            pz[j] += dt * vz[j]
        st[4] -= st[2] * dt
        n_old = nv - int(prm[11]) if prm[11] > 0 else 0    # the oldest past the count
        k = 0
        for j in range(nv):
            if px[j] > prm[10] or j < n_old:
                g = gam[j]
                st[2] += g
                st[3] += g * pz[j]
                st[4] -= g * px[j]
                fx_ = px[j] - t
                st[5] += g * fx_
                st[6] += g * pz[j]
                st[7] += 0.5 * g * (fx_ * fx_ + pz[j] * pz[j])
            else:
                px[k] = px[j]
                pz[k] = pz[j]
                gam[k] = gam[j]
                born[k] = born[j]
                edge[k] = edge[j]
                cnt[k] = cnt[j]
                k += 1
        nv = k
        if prm[13] > 0.0:                    # amalgamation of the old wake (merge_allowed)
            last0 = -1
            last1 = -1
            k = 0
            for j in range(nv):
                i = last1 if edge[j] > 0.0 else last0
                if i >= 0:
                    xm = min(px[i], px[j]) - 1.0
                    if (xm > prm[13] and gam[i] * gam[j] > 0.0
                            and cnt[i] + cnt[j] <= 1.0 + math.floor(xm / prm[13])):
                        g = gam[i] + gam[j]
                        dx = px[i] - px[j]
                        dz = pz[i] - pz[j]
                        st[7] += 0.5 * gam[i] * gam[j] / g * (dx * dx + dz * dz)
                        px[i] = (gam[i] * px[i] + gam[j] * px[j]) / g
                        pz[i] = (gam[i] * pz[i] + gam[j] * pz[j]) / g
                        gam[i] = g
                        cnt[i] += cnt[j]
                        born[i] = born[j]
                        continue
                px[k] = px[j]
                pz[k] = pz[j]
                gam[k] = gam[j]
                born[k] = born[j]
                edge[k] = edge[j]
                cnt[k] = cnt[j]
                if edge[j] > 0.0:
                    last1 = k
                else:
                    last0 = k
                k += 1
            nv = k
    ep_x, ep_z = math.sin(beta), math.cos(beta)
    s, c = math.sin(theta), math.cos(theta)
    etx, etz = c, -s
    enx, enz = s, c
    pvx, pvz = h * ep_x, h * ep_z
    lex, lez = pvx - pivot * etx, pvz - pivot * etz
    tex, tez = pvx + (1.0 - pivot) * etx, pvz + (1.0 - pivot) * etz
    nn = xi.size
    nx = lex + xi * etx
    nz = lez + xi * etz
    w_kin = (s - hdot * math.cos(theta - beta)) + thetadot * (xi - pivot)
    vtex = 1.0 - (hdot * ep_x - (1.0 - pivot) * thetadot * enx)
    vtez = -(hdot * ep_z - (1.0 - pivot) * thetadot * enz)
    vlex = 1.0 - (hdot * ep_x + pivot * thetadot * enx)
    vlez = -(hdot * ep_z + pivot * thetadot * enz)
    dtn = delta / prm[12]
    if st[8] > 0.0:
        ptx, ptz = tex + (st[9] - tex) / 3.0, tez + (st[10] - tez) / 3.0
    else:
        ptx, ptz = tex + 0.5 * dtn * vtex, tez + 0.5 * dtn * vtez
    if st[11] > 0.0:
        plx, plz = lex + (st[12] - lex) / 3.0, lez + (st[13] - lez) / 3.0
    else:
        plx, plz = lex + 0.5 * dtn * vlex, lez + 0.5 * dtn * vlez
    # 2. the sheet, the new trailing- and leading-edge vortices
    d44 = delta ** 4
    n_prev = nv
    proj = np.empty((nn, 3))
    for i in range(nn):
        u = 0.0
        w = 0.0
        for j in range(nv):
            dx = nx[i] - px[j]
            dz = nz[i] - pz[j]
            d2 = dx * dx + dz * dz
            f = 0.5 / math.pi / math.sqrt(d2 * d2 + d44)
            kf[i, j] = f                 # the node-vortex kernel, reused in 4. and 5.
            u += gam[j] * f * dz
            w -= gam[j] * f * dx
        proj[i, 0] = u * enx + w * enz + w_kin[i]
        for col in range(2):
            qx = ptx if col == 0 else plx
            qz = ptz if col == 0 else plz
            dx = nx[i] - qx
            dz = nz[i] - qz
            d2 = dx * dx + dz * dz
            f = 0.5 / math.pi / math.sqrt(d2 * d2 + d44)
            proj[i, 1 + col] = (f * dz) * enx + (-f * dx) * enz
    coef = np.zeros((5, 3))
    for col in range(3):
        for k in range(4):
            acc = 0.0
            for i in range(nn):
                acc += cosm[k, i] * proj[i, col]
            coef[k, col] = (1.0 / math.pi) * dth * acc if k == 0 else \
                -(2.0 / math.pi) * dth * acc
        b = -0.5 * (1.0 - prm[5]) * (coef[0, col] + 0.5 * coef[1, col])
        coef[0, col] += b
        coef[4, col] = b
    gb = np.empty(3)
    for col in range(3):
        gb[col] = math.pi * (coef[0, col] + 0.5 * coef[1, col] + coef[4, col])
    g_free = st[2]
    for j in range(nv):
        g_free += gam[j]
    g_tev = -(gb[0] + g_free) / (gb[1] + 1.0)
    a = coef[:, 0] + g_tev * coef[:, 1]
    g_lev = 0.0
    crit = prm[3] * math.hypot(vlex, vlez) if prm[4] > 0.0 else prm[3]
    if abs(a[0]) > crit:
        target = math.copysign(crit, a[0])
        m00, m01 = coef[0, 1], coef[0, 2]
        m10, m11 = gb[1] + 1.0, gb[2] + 1.0
        r0, r1 = target - coef[0, 0], -(gb[0] + g_free)
        det = m00 * m11 - m01 * m10
        g_tev = (r0 * m11 - m01 * r1) / det
        g_lev = (m00 * r1 - r0 * m10) / det
        a = coef[:, 0] + g_tev * coef[:, 1] + g_lev * coef[:, 2]
    st[15] = a[0]
    px[nv], pz[nv], gam[nv], born[nv], edge[nv], cnt[nv] = ptx, ptz, g_tev, t, 0.0, 1.0
    nv += 1
    st[8], st[9], st[10] = 1.0, ptx, ptz
    st[16] = 0.0
    if g_lev != 0.0:
        px[nv], pz[nv], gam[nv], born[nv], edge[nv], cnt[nv] = plx, plz, g_lev, t, 1.0, 1.0
        nv += 1
        st[11], st[12], st[13] = 1.0, plx, plz
        st[16] = 1.0
    else:
        st[11] = 0.0
    st[0] = nv
    # 3. impulse and angular impulse (fluid frame) of all the vorticity
    bb = a[4]
    gbound = math.pi * (a[0] + 0.5 * a[1] + bb)
    m1 = 0.25 * math.pi * (a[0] + a[1] - 0.5 * a[2] + 3.0 * bb)
    m2 = math.pi * (a[0] / 8.0 + 5.0 * a[1] / 32.0 - a[2] / 8.0 + a[3] / 32.0 + 5.0 * bb / 8.0)
    ix = gbound * lez + m1 * etz + st[3]
    iz = -gbound * lex - m1 * etx + st[4]
    flx = lex - t
    s1x = gbound * flx + m1 * etx + st[5]
    s1z = gbound * lez + m1 * etz + st[6]
    s2 = 0.5 * (gbound * (flx * flx + lez * lez) + 2.0 * m1 * (flx * etx + lez * etz) + m2) \
        + st[7]
    for j in range(nv):
        g = gam[j]
        ix += g * pz[j]
        iz -= g * px[j]
        fxj = px[j] - t
        s1x += g * fxj
        s1z += g * pz[j]
        s2 += 0.5 * g * (fxj * fxj + pz[j] * pz[j])
    # 4. the free vortices' velocity until the next step: free vortices (each pair once)
    #    + bound sheet; the node-vortex kernel is kept for the thickness force below
    for j in range(nv):
        vx[j] = 1.0
        vz[j] = 0.0
    for i in range(nv):
        for j in range(i + 1, nv):
            dx = px[i] - px[j]
            dz = pz[i] - pz[j]
            d2 = dx * dx + dz * dz
            f = 0.5 / math.pi / math.sqrt(d2 * d2 + d44)
            vx[i] += gam[j] * f * dz
            vz[i] -= gam[j] * f * dx
            vx[j] -= gam[i] * f * dz
            vz[j] += gam[i] * f * dx
    node_g = np.empty(nn)
    for i in range(nn):
        val = a[0] * (1.0 + cos_th[i]) + bb * (1.0 - cos_th[i])
        sk = 0.0
        for k in range(3):
            sk += a[1 + k] * sinm[k, i]
        node_g[i] = dth * (val + sk * sin_th[i])
    for i in range(nn):
        for j in range(n_prev, nv):       # the new vortices' kernel columns
            dx = nx[i] - px[j]
            dz = nz[i] - pz[j]
            d2 = dx * dx + dz * dz
            kf[i, j] = 0.5 / math.pi / math.sqrt(d2 * d2 + d44)
        ng = node_g[i]
        for j in range(nv):
            f = ng * kf[i, j]
            vx[j] -= f * (nz[i] - pz[j])
            vz[j] += f * (nx[i] - px[j])
    # 5. the pressure force on the thickness (first order in t/c)
    f_thick = 0.0
    if prm[9] > 0.0:
        for i in range(nn):
            u0x = 0.0
            u0z = 0.0
            ucv = 0.0
            for j in range(nv):
                gf = gam[j] * kf[i, j]
                dx = nx[i] - px[j]
                dz = nz[i] - pz[j]
                u0x += gf * dz
                u0z -= gf * dx
                ucv += gf * (vx[j] * dz - vz[j] * dx)
            wx, wz = 1.0 + u0x, u0z
            wt = wx * etx + wz * etz
            fn = wx * enx + wz * enz
            vnx = hdot * ep_x - (xi[i] - pivot) * thetadot * enx
            vnz = hdot * ep_z - (xi[i] - pivot) * thetadot * enz
            wn = vnx * enx + vnz * enz
            gs = 2.0 * a[0] * le_shape[i]
            gr = 2.0 * bb * te_shape[i]
            for k in range(3):
                gr += 2.0 * a[1 + k] * sinm[k, i]
            p_sum = -wt * wt + wn * wn - 2.0 * wn * fn - 0.25 * gr * (2.0 * gs + gr) + 2.0 * ucv
            f_thick += p_sum * slope[i]
        f_thick *= prm[9]
    # 6. history and the causal derivative
    n_hist = int(st[14])
    if n_hist == 3:
        for r in range(2):
            for q in range(6):
                hist[r, q] = hist[r + 1, q]
        n_hist = 2
    hist[n_hist, 0], hist[n_hist, 1], hist[n_hist, 2] = t, ix, iz
    hist[n_hist, 3], hist[n_hist, 4], hist[n_hist, 5] = s1x, s1z, s2
    n_hist += 1
    st[14] = n_hist
    st[1] = t
    if n_hist < 3:
        st[17] = 0.0
        st[18] = 0.0
        return 0.0, 0.0, 0.0
    h1 = hist[1, 0] - hist[0, 0]
    h2 = hist[2, 0] - hist[1, 0]
    c0 = h2 / (h1 * (h1 + h2))
    c1 = -(h1 + h2) / (h1 * h2)
    c2 = (h1 + 2.0 * h2) / (h2 * (h1 + h2))
    d = np.empty(5)
    for q in range(5):
        d[q] = c0 * hist[0, q + 1] + c1 * hist[1, q + 1] + c2 * hist[2, q + 1]
    ox, oz = pvx - t, pvz
    moment = d[4] - (d[2] * ox + d[3] * oz)
    vmx = 1.0 - (hdot * ep_x - (0.5 - pivot) * thetadot * enx)
    vmz = -(hdot * ep_z - (0.5 - pivot) * thetadot * enz)
    vt = vmx * etx + vmz * etz
    speed = max(abs(vt), 1e-9)
    cf = prm[6] * 2.0 * 1.328 / math.sqrt(prm[7] * speed)
    fr = 0.5 * cf * speed * vt
    lost = (1.0 - prm[8]) * math.pi * a[0] * a[0]
    st[17] = fr * etx + (lost + f_thick) * etx
    st[18] = fr * etz + (lost + f_thick) * etz
    return d[0] + st[17], d[1] + st[18], moment


class CompiledMarcher:
    """:class:`VortexMarcher` as one compiled function per step (numba; the onboard path).

    The same algorithm and parameters, with constant vortex cores
    (``diffusion = 0``).  Without numba the same code runs interpreted (slow,
    equal).
    """

    def __init__(self, params: VortexParams, pivot: float = 0.25, beta: float = 0.0,
                 dt: float = 0.04, max_vortices: Optional[int] = None, capacity: int = 4096,
                 merge_distance: Optional[float] = None):
        """Start with a plate at rest in a fluid at rest (see :class:`VortexMarcher`)."""
        if params.diffusion:
            raise ValueError(f'diffusion = {params.diffusion!r} is invalid for the compiled '
                             'marcher: allowed 0 (use VortexMarcher)')
        check_range('pivot x_p (fraction of chord)', pivot, 0.0, 1.0)
        check_range('dt (nominal step, c/U inf)', dt, 0.0, None, low_open=True)
        _check_bounds(max_vortices, merge_distance)
        self.params = params
        self._prm = np.array([pivot, check_finite('beta [rad]', beta), params.core * dt,
                              params.lesp_crit, 1.0 if params.lesp_local else 0.0,
                              params.kutta, params.friction, params.reynolds, params.suction,
                              params.thickness, params.far_wake,
                              float(max_vortices or 0), params.core,
                              float(merge_distance or 0.0)])
        cap = int(capacity)
        self._arrays = [np.zeros(cap) for _ in range(8)]   # px pz gam born vx vz edge cnt
        self._kf = np.empty((N_THETA, cap + 2))
        self._st = np.zeros(19)
        self._st[1] = np.nan
        self._hist = np.zeros((3, 6))

    @property
    def nv(self) -> int:
        """Free vortices inducing velocity."""
        return int(self._st[0])

    @property
    def extra(self) -> Tuple[float, float]:
        """Friction, lost suction and thickness force of the last step (in its force)."""
        return float(self._st[17]), float(self._st[18])

    @property
    def impulse(self) -> np.ndarray:
        """The last step's impulse ``Σ Γ (z, −x)``."""
        return self._hist[min(int(self._st[14]), 3) - 1, 1:3].copy()

    @property
    def a0(self) -> float:
        """The last step's LESP ``A0``."""
        return float(self._st[15])

    def step(self, t: float, h: float, hdot: float, theta: float,
             thetadot: float) -> Tuple[float, float, float]:
        """Advance to ``t`` with ``(ĥ, ḣ, θ, θ̇)``; ``(F̂x, F̂z, M̂)`` (see VortexMarcher.step)."""
        st = self._st
        if st[1] == st[1] and not t > st[1]:
            raise ValueError(f't = {t!r} is invalid: allowed > the previous step {st[1]!r} '
                             '(c/U inf)')
        if st[0] + 2 > self._arrays[0].size:
            self._arrays = [np.concatenate([a, np.zeros_like(a)]) for a in self._arrays]
            self._kf = np.empty((N_THETA, self._arrays[0].size + 2))
        return compiled(_march_step)(st, *self._arrays, self._kf, self._hist, float(t),
                                     float(h), float(hdot), float(theta), float(thetadot),
                                     self._prm, *_TABLES)
