r"""The analytic yo-yo model of Kojima & Iwase §II, by the projection method (Eq. 1-9).

Coordinates (Eq. 1) :math:`q_a = [\theta, \theta_s, x_t, y_t, x, y]`, independent velocities
:math:`v = [\dot\theta, \dot\theta_s, \dot x_t, \dot y_t]`. The yo-yo centre is
:math:`p = c(\theta, \theta_s) + (x_t, y_t)` with a phase-dependent :math:`c` (Eq. 4, 7, 8), so
:math:`\dot q_a = D v` with :math:`D = [I_4;\ \partial p/\partial v]` and Eq. (9)

.. math::  D^T M D \dot v + D^T M \dot D v = D^T h

is, written out, :math:`M_r \dot v = f` with

.. math::
    M_r = M_{spin} + \mathrm{diag}(0, 0, m_t, m_t) + m\, D_p^T D_p, \qquad D_p = [c_\theta, c_s, I_2]

    f = h_v + D_p^T m (g_{vec} - b), \qquad b = c_{\theta\theta}\dot\theta^2
        + 2 c_{\theta s}\dot\theta\dot\theta_s + c_{ss}\dot\theta_s^2

(:math:`b = \dot D v` for the centre). :math:`M_{spin}` is
:math:`[[J, -J], [-J, J + J_s]]` for the exact spin energy :math:`\tfrac12 J(\dot\theta -
\dot\theta_s)^2` (θ is the spin relative to the string, DESIGN §2) or the paper's diagonal
:math:`\mathrm{diag}(J, J_s)` (Eq. 2). Generalised forces (Eq. 3):
:math:`h_v = [-R(\theta) e \dot\theta,\ -c \dot\theta_s,\ F_x,\ F_y - m_t g]`.

Coordinates that are not free (θ_s held, hand fixed) have zero acceleration; the free ones
solve :math:`M_{FF} a_F = f_F`.

The unwinding angle θ runs monotonically through the phases (DESIGN §2): right for
θ < θ_b, transition for θ_b <= θ < θ_b + π (θ_t = θ - θ_b), left for θ >= θ_b + π
(θ_l = θ - θ_b - π). The bottom is θ = θ_b + π/2.

The swing at the bottom (``model.theta_s = transition``). The observer's model holds θ_s
(Eq. 22), which drops what the string's swing costs at each bottom: the centre swinging under
the string end drags the string angle against its friction c, a loss whose share of the energy
grows as η = J / (m r²) falls (docs/identify.md, "The string's swing"). With θ_s free everywhere
the model is stiff near full wind (the swing's effective inertia goes to J_s as L -> 0, rate
c / J_s ~ 1e6 1/s) and needs Radau. ``transition`` frees θ_s only in the transition, where the
string is fully out (rate ~1e2 1/s, fine for the fixed step), and holds it in the fall and the
climb, where the exact coupling leaves no torque on it (λ_s = 0). At the exit the string angle
returns to 0 (free, it returns overdamped within ~10-50 ms) and the swing's kinetic energy goes
back to the spin. Against the model with θ_s free (Radau), TABLE II's first four bottoms agree to
3 ms (held: 76 ms); a 73 g yo-yo with η = 3.7 to 33 ms (held: 183 ms at the 3rd bottom), where
the free model loses part of the swing's energy in the return too.

Everything here is scalar Python on purpose: the systems are 1-4 DOF, and per-call numpy overhead
would cost more than the arithmetic (see ``yoyo bench``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum

from yoyo.config import HandConfig, ModelConfig, YoyoParams

__all__ = ["Phase", "Spool", "YoyoModel", "STATE_NAMES", "propagated"]

TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi

#: Order of the 8-vector state used by the model: q then v.
STATE_NAMES = ("theta", "theta_s", "x_t", "y_t", "theta_dot", "theta_s_dot", "x_t_dot", "y_t_dot")


class Phase(IntEnum):
    """The three constraint sets of Fig. 3."""

    RIGHT = 0
    TRANSITION = 1
    LEFT = 2


@dataclass(frozen=True)
class Spool:
    r"""Geometry of the winding: R(θ), L(θ) in each phase (Eq. 5-8).

    ``variant='thick'``: :math:`R = r_s - l_w\theta/2\pi`, :math:`L = r_s\theta - l_w\theta^2/4\pi`
    on the right (so dL/dθ = R, rolling without slip); on the left the mirror
    :math:`R = r + l_w\theta_l/2\pi`, :math:`L = l - (r\theta_l + l_w\theta_l^2/4\pi)`
    (``left_length='mirror'``, DESIGN §2) or Eq. (7) as printed, with a minus sign inside the
    bracket (``left_length='paper'``). ``variant='past'``: R ≡ r, L = rθ, θ_b = l/r.
    """

    r: float
    r_s: float
    l: float
    l_w: float
    theta_b: float
    left_paper: bool = False

    @classmethod
    def from_params(cls, p: YoyoParams, variant: str = "thick", left_length: str = "mirror") -> Spool:
        if variant == "past":
            return cls(r=p.r, r_s=p.r, l=p.l, l_w=0.0, theta_b=p.l / p.r,
                       left_paper=left_length == "paper")
        return cls(r=p.r, r_s=p.r_s, l=p.l, l_w=p.l_w, theta_b=p.theta_b,
                   left_paper=left_length == "paper")

    @property
    def theta_bottom(self) -> float:
        """Unwinding angle at the bottom (middle of the transition) [rad]."""
        return self.theta_b + HALF_PI

    @property
    def theta_left(self) -> float:
        """Unwinding angle where the left phase begins [rad]."""
        return self.theta_b + math.pi

    @property
    def theta_end(self) -> float:
        """Unwinding angle at which the left phase has rewound all the string (L = 0) [rad]."""
        k = self.l_w / (4.0 * math.pi)
        if self.left_paper and k > 0.0:
            # l - r th + k th^2 = 0, smallest positive root (if any; else never rewinds fully)
            disc = self.r ** 2 - 4.0 * k * self.l
            th = (self.r - math.sqrt(disc)) / (2.0 * k) if disc >= 0.0 else math.inf
        elif k > 0.0:
            th = (-self.r + math.sqrt(self.r ** 2 + 4.0 * k * self.l)) / (2.0 * k)
        else:
            th = self.l / self.r
        return self.theta_left + th

    def phase(self, theta: float) -> Phase:
        if theta < self.theta_b:
            return Phase.RIGHT
        if theta < self.theta_left:
            return Phase.TRANSITION
        return Phase.LEFT

    def length_radius(self, theta: float, phase: Phase | None = None
                      ) -> tuple[float, float, float, float, float]:
        """(L, R, dL/dθ, dR/dθ, d²L/dθ²) at unwinding angle θ; in the transition L = l, R = r.

        ``phase`` pins the formulas of one phase (extended smoothly past its ends); by default
        the phase is the one θ lies in.
        """
        k = self.l_w / TWO_PI
        phase = self.phase(theta) if phase is None else phase
        if phase == Phase.RIGHT:
            R = self.r_s - k * theta
            return self.r_s * theta - 0.5 * k * theta * theta, R, R, -k, -k
        if phase == Phase.TRANSITION:
            return self.l, self.r, 0.0, 0.0, 0.0
        tl = theta - self.theta_left
        if self.left_paper:
            return (self.l - (self.r * tl - 0.5 * k * tl * tl), self.r + k * tl,
                    -self.r + k * tl, k, k)
        R = self.r + k * tl
        return self.l - (self.r * tl + 0.5 * k * tl * tl), R, -R, k, -k

    def centre(self, theta: float, theta_s: float, phase: Phase | None = None):
        """Centre offset c from the hand and its derivatives (Eq. 4, 7, 8).

        Returns the 12 floats (cx, cy, c_th x, c_th y, c_s x, c_s y, c_thth x, c_thth y,
        c_ths x, c_ths y, c_ss x, c_ss y) and the friction lever R. ``phase`` pins one phase's
        constraint (an integrator step must not mix phases: the accelerations jump across a
        boundary); by default it is the phase θ lies in.
        """
        phase = self.phase(theta) if phase is None else phase
        s, co = math.sin(theta_s), math.cos(theta_s)
        ux, uy = s, -co            # unit vector down the string
        nx, ny = co, s             # normal: du/dθ_s = n, dn/dθ_s = -u
        if phase == Phase.TRANSITION:                           # transition, Eq. (8)
            a = theta_s - (theta - self.theta_b)
            Nx, Ny = math.cos(a), math.sin(a)
            Px, Py = -Ny, Nx                                       # dN/dα
            r, l = self.r, self.l
            return (l * ux + r * Nx, l * uy + r * Ny,
                    -r * Px, -r * Py,
                    l * nx + r * Px, l * ny + r * Py,
                    -r * Nx, -r * Ny,
                    r * Nx, r * Ny,
                    -l * ux - r * Nx, -l * uy - r * Ny), r
        L, R, dL, dR, ddL = self.length_radius(theta, phase)
        sg = 1.0 if phase == Phase.RIGHT else -1.0             # right: c = L u + R n; left: L u - R n
        return (L * ux + sg * R * nx, L * uy + sg * R * ny,
                dL * ux + sg * dR * nx, dL * uy + sg * dR * ny,
                L * nx - sg * R * ux, L * ny - sg * R * uy,
                ddL * ux, ddL * uy,
                dL * nx - sg * dR * ux, dL * ny - sg * dR * uy,
                -L * ux - sg * R * nx, -L * uy - sg * R * ny), R


def _solve(A: list[list[float]], b: list[float]) -> list[float]:
    """Gaussian elimination with partial pivoting for the tiny (1-4) systems here."""
    n = len(b)
    if n == 1:
        return [b[0] / A[0][0]]
    if n == 2:
        a, bb, c, d = A[0][0], A[0][1], A[1][0], A[1][1]
        det = a * d - bb * c
        return [(d * b[0] - bb * b[1]) / det, (a * b[1] - c * b[0]) / det]
    A = [row[:] for row in A]
    b = b[:]
    for i in range(n):
        p = max(range(i, n), key=lambda k: abs(A[k][i]))
        if p != i:
            A[i], A[p] = A[p], A[i]
            b[i], b[p] = b[p], b[i]
        piv = A[i][i]
        for k in range(i + 1, n):
            f = A[k][i] / piv
            if f:
                row_k, row_i = A[k], A[i]
                for j in range(i, n):
                    row_k[j] -= f * row_i[j]
                b[k] -= f * b[i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (b[i] - sum(A[i][j] * x[j] for j in range(i + 1, n))) / A[i][i]
    return x


def propagated(model: ModelConfig) -> ModelConfig:
    """``model`` as the observer and the identification propagate it: θ_s held, or free in the
    transition only when ``model.theta_s = transition`` (never free everywhere: that needs Radau)."""
    return replace(model, theta_s="transition" if model.theta_s == "transition" else "held")


def solve3(a, b, c, d, e, f, r0, r1, r2) -> tuple[float, float, float]:
    """The symmetric system [[a, b, c], [b, d, e], [c, e, f]] x = r by Cramer's rule."""
    m0, m1, m2 = d * f - e * e, b * f - c * e, b * e - c * d
    det = a * m0 - b * m1 + c * m2
    return ((r0 * m0 - b * (r1 * f - e * r2) + c * (r1 * e - d * r2)) / det,
            (a * (r1 * f - e * r2) - r0 * m1 + c * (b * r2 - c * r1)) / det,
            (a * (d * r2 - e * r1) - b * (b * r2 - c * r1) + r0 * m2) / det)


class YoyoModel:
    """The analytic model: accelerations, string tension and energy for one configuration.

    Parameters
    ----------
    params : YoyoParams
        The yo-yo as this model believes it (``Config.model_params``).
    model : ModelConfig
        Variant, string angle, coupling, left-length form.
    hand : HandConfig
        ``fixed``: the hand is clamped; ``force``: the hand slides vertically under the holding
        servo :math:`F_y = F_{ff} + k_p (y_0 - y_t) - k_d \\dot y_t` plus the control force
        :attr:`u_y` (zero-order hold, set by the caller).
    """

    def __init__(self, params: YoyoParams, model: ModelConfig, hand: HandConfig):
        self.params = params
        self.spool = Spool.from_params(params, model.variant, model.left_length)
        self.theta_s_free = model.theta_s == "free"
        self.exact = model.coupling == "exact"
        self.hand = hand
        self.hand_mode = hand.mode
        self.smooth_switch = model.switch == "smooth"
        self.free = tuple([0] + ([1] if self.theta_s_free else [])
                          + ([3] if self.hand_mode == "force" else []))
        # theta_s = transition: the string angle is free in the transition only (module doc,
        # "The swing at the bottom"); ``free`` stays the set of the fall and climb
        self.swing_at_bottom = model.theta_s == "transition"
        #: the coordinates of the linearised (reduced) state: those free in some phase
        self.reduced = tuple(sorted(self.free + (1,))) if self.swing_at_bottom else self.free
        self.u_y = 0.0      # controller's pull beyond holding [N] (force mode only)
        p = params
        self.feedforward = (p.m + p.m_t) * p.g if hand.feedforward else 0.0  # servo gravity term [N]

    # -- inputs ---------------------------------------------------------------------------------

    def hand_force(self, y_t: float, y_t_dot: float) -> float:
        """Total vertical force on the hand slide [N]: holding servo plus the control pull."""
        h = self.hand
        return self.feedforward + h.kp * (h.y0 - y_t) - h.kd * y_t_dot + self.u_y

    # -- dynamics -------------------------------------------------------------------------------

    def mass_and_force(self, t: float, x, phase: Phase | None = None) -> tuple:
        """Reduced mass matrix M_r (4x4, lists), force f (4), and centre data at state x."""
        p = self.params
        th, ths, _xt, yt, thd, thsd, _xtd, ytd = x
        (cx, cy, ax, ay, sx, sy, aax, aay, asx, asy, ssx, ssy), R = self.spool.centre(th, ths, phase)
        m = p.m
        k = p.J if self.exact else 0.0
        bx = aax * thd * thd + 2.0 * asx * thd * thsd + ssx * thsd * thsd
        by = aay * thd * thd + 2.0 * asy * thd * thsd + ssy * thsd * thsd
        gx, gy = -m * bx, -m * (p.g + by)                     # m (g_vec - b)
        M = [[p.J + m * (ax * ax + ay * ay), -k + m * (ax * sx + ay * sy), m * ax, m * ay],
             [0.0, k + p.J_s + m * (sx * sx + sy * sy), m * sx, m * sy],
             [0.0, 0.0, m + p.m_t, 0.0],
             [0.0, 0.0, 0.0, m + p.m_t]]
        for i in range(4):
            for j in range(i):
                M[i][j] = M[j][i]
        Fy = self.hand_force(yt, ytd) if self.hand_mode == "force" else 0.0
        f = [-R * p.e * thd + ax * gx + ay * gy,
             -p.c * thsd + sx * gx + sy * gy,
             gx,
             Fy - p.m_t * p.g + gy]
        return M, f, (cx, cy, ax, ay, sx, sy, bx, by)

    def accelerations(self, t: float, x, phase: Phase | None = None) -> tuple[list[float], float]:
        """(v̇ as 4 floats, string tension [N]) at time t and state x (8 floats).

        ``phase`` pins the constraint set (default: the phase θ lies in)."""
        M, f, (cx, cy, ax, ay, sx, sy, bx, by) = self.mass_and_force(t, x, phase)
        a = [0.0, 0.0, 0.0, 0.0]            # the coordinates that are not free stay put
        free = self.free
        if self.swing_at_bottom:
            free = self.free_in(self.spool.phase(x[0]) if phase is None else phase)
        rhs = [f[i] for i in free]
        if len(free) == 3 and self.swing_at_bottom:      # (θ, θ_s, y_t): as the compiled kernel
            sol = solve3(M[0][0], M[0][1], M[0][3], M[1][1], M[1][3], M[3][3], *rhs)
        else:
            sol = _solve([[M[i][j] for j in free] for i in free], rhs)
        for i, val in zip(free, sol):
            a[i] = val
        # force of the string on the yo-yo: m (p_ddot - g_vec); tension is its component
        # pointing up the string (towards the hand), -u = (-sin θ_s, cos θ_s).
        m = self.params.m
        px = ax * a[0] + sx * a[1] + a[2] + bx
        py = ay * a[0] + sy * a[1] + a[3] + by
        ths = x[1]
        tension = m * (py + self.params.g) * math.cos(ths) - m * px * math.sin(ths)
        return a, tension

    def free_in(self, phase: Phase) -> tuple:
        """The free coordinates in ``phase``: :attr:`free`, and θ_s in the transition with
        ``theta_s = transition``."""
        return self.reduced if phase == Phase.TRANSITION else self.free

    def kinetic_split(self, x) -> tuple[float, float, float]:
        """(a, b, c): the kinetic energy ½ vᵀ M v as a θ̇² + b θ̇ + c [J], the other velocities
        as they are."""
        M, _, _ = self.mass_and_force(0.0, x)
        v = x[4:8]
        b = c = 0.0
        for i in range(1, 4):
            b += M[0][i] * v[i]
            for j in range(1, 4):
                c += v[i] * M[i][j] * v[j]
        return 0.5 * M[0][0], b, 0.5 * c

    def kinetic_energy(self, x) -> float:
        """½ vᵀ M v over all four coordinates [J] (:meth:`kinetic_split`)."""
        a, b, c = self.kinetic_split(x)
        return (a * x[4] + b) * x[4] + c

    def deriv(self, t: float, x, phase: Phase | None = None) -> list[float]:
        """dx/dt for the 8-vector state (q, v)."""
        a, _ = self.accelerations(t, x, phase)
        return [x[4], x[5], x[6], x[7], a[0], a[1], a[2], a[3]]

    # -- observables ----------------------------------------------------------------------------

    def centre_position(self, x) -> tuple[float, float]:
        """Yo-yo centre (x, y) in the world [m]."""
        c = self.spool.centre(x[0], x[1])[0]
        return c[0] + x[2], c[1] + x[3]

    def energy(self, x) -> float:
        """Total mechanical energy [J]: kinetic + gravity (+ servo spring in force mode)."""
        p = self.params
        M, _, _ = self.mass_and_force(0.0, x)
        v = x[4:8]
        T = 0.5 * sum(v[i] * M[i][j] * v[j] for i in range(4) for j in range(4))
        _, yc = self.centre_position(x)
        V = p.m * p.g * yc + p.m_t * p.g * x[3]
        if self.hand_mode == "force":
            h = self.hand
            V += 0.5 * h.kp * (x[3] - h.y0) ** 2 - self.feedforward * x[3]
        return T + V

    def spin_energy(self, x) -> float:
        """E = J θ̇² / 2, the energy of the controller (paper §IV) [J]."""
        return 0.5 * self.params.J * x[4] ** 2

    # -- state ----------------------------------------------------------------------------------

    def initial_state(self, theta: float = 0.0, theta_dot: float = 0.0) -> list[float]:
        """Fully wound (θ = 0) at rest, hand at its rest height, string vertical."""
        h = self.hand
        return [theta, 0.0, h.x0, h.y0, theta_dot, 0.0, 0.0, 0.0]

    def switch_velocity(self, t: float, x_before, theta_new: float) -> list[float]:
        """Velocity after crossing a phase boundary (the centre's velocity map has a kink there).

        ``smooth`` (default): the limit of a spool whose radius change ends smoothly over a
        vanishing angle. Over that vanishing interval only the θ-direction sees an unbounded
        force, so the momenta of the other free coordinates are conserved, and with no
        dissipation the Jacobi energy T2 - T0 is conserved too; θ̇ keeps its sign. ``continuous``:
        v is kept as it is (DESIGN §2 says the kink is O(l_w / 2π); this loses or gains
        ~2e-5 of the kinetic energy per switch).
        """
        if self.swing_at_bottom and self.spool.phase(x_before[0]) == Phase.TRANSITION:
            return self._leave_transition(t, x_before, theta_new)
        return self._switch_held(t, x_before, theta_new)

    def _switch_held(self, t: float, x_before, theta_new: float) -> list[float]:
        """:meth:`switch_velocity` over the free coordinates of the fall and climb."""
        x_new = list(x_before)
        x_new[0] = theta_new
        if not self.smooth_switch:
            return x_new
        free = self.free
        Mb, _, _ = self.mass_and_force(t, x_before)
        Ma, _, _ = self.mass_and_force(t, x_new)
        v = list(x_before[4:8])
        pres = [j for j in range(4) if j not in free]

        def parts(M, vf):
            # T2 - T0 over the free velocities vf with the prescribed ones fixed; momenta p_F
            full = v[:]
            for i, val in zip(free, vf):
                full[i] = val
            pF = [sum(M[i][j] * full[j] for j in range(4)) for i in free]
            T2 = 0.5 * sum(full[i] * M[i][j] * full[j] for i in free for j in free)
            T0 = 0.5 * sum(full[i] * M[i][j] * full[j] for i in pres for j in pres)
            return pF, T2 - T0

        pF_b, h_b = parts(Mb, [v[i] for i in free])
        # v_F = v0 + s w with (Ma_FF v_F + Ma_FP v_P)_j = pF_b_j for j != θ, w = Ma_FF^-1 e_θ.
        MFF = [[Ma[i][j] for j in free] for i in free]
        rhs = [pF_b[k] - sum(Ma[i][j] * v[j] for j in pres) for k, i in enumerate(free)]
        rhs[0] = 0.0
        v0 = _solve(MFF, rhs)
        w = _solve(MFF, [1.0] + [0.0] * (len(free) - 1))
        T0 = 0.5 * sum(v[i] * Ma[i][j] * v[j] for i in pres for j in pres)
        # T2(v0 + s w) - T0 = h_b: quadratic in s (MFF w = e_θ so w^T MFF w = w_θ, v0^T MFF w = v0_θ)
        qa = 0.5 * w[0]
        qb = v0[0]
        qc = 0.5 * sum(v0[a] * MFF[a][b] * v0[b] for a in range(len(free)) for b in range(len(free))) \
            - T0 - h_b
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:          # cannot happen for a positive-definite M; keep v as a fallback
            return x_new
        sq = math.sqrt(disc)
        roots = ((-qb + sq) / (2 * qa), (-qb - sq) / (2 * qa))
        best = None
        for s in roots:
            vf = [v0[a] + s * w[a] for a in range(len(free))]
            if best is None or abs(vf[0] - v[0]) < abs(best[0] - v[0]):
                best = vf
        for i, val in zip(free, best):
            x_new[4 + i] = val
        return x_new

    def _leave_transition(self, t: float, x_before, theta_new: float) -> list[float]:
        """The switch out of the transition with ``theta_s = transition``: the string angle
        returns to 0 (its overdamped return against c, ~10 ms at the bottom, is taken as
        instantaneous), the switch of the held model follows, and θ̇ is set so that the kinetic
        energy, the swing's included, is what it was (the root nearest the switch's θ̇)."""
        x = list(x_before)
        kinetic = self.kinetic_energy(x)
        x[1] = x[5] = 0.0
        x_new = self._switch_held(t, x, theta_new)
        a, b, c = self.kinetic_split(x_new)
        disc = b * b - 4.0 * a * (c - kinetic)
        if disc >= 0.0:
            r1, r2 = (-b + math.sqrt(disc)) / (2.0 * a), (-b - math.sqrt(disc)) / (2.0 * a)
            x_new[4] = r1 if abs(r1 - x_new[4]) <= abs(r2 - x_new[4]) else r2
        return x_new
