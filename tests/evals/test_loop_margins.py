"""Margins of loops linearised from diagrams, against references derived by hand in this file
(python-control on the hand-written loop, closed-form ZOH discretisations), never the engine's
own numbers: the mass-spring-damper under PI, the seed's computed-torque arm (Table 8.1), a
first-order plant under discrete P, a plant under a PID with a filtered derivative, and a
multirate loop."""
from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
from scipy import optimize

from coordsim.cli import main as cli_main
from coordsim.engine.analysis.linearize import linearize_loop, operating_point
from coordsim.engine.analysis.loop_margins import loop_figures
from coordsim.engine.report import report as rp

ROOT = Path(__file__).resolve().parents[2]
MSD = ROOT / "diagrams" / "examples" / "msd_pi_delay.yaml"
CH8 = ROOT / "diagrams" / "ch8_delay_margins.yaml"


# --------------------------------------------------------------------------- references


def _delayed_zoh(Pc: control.StateSpace, Ts: float, xi: float) -> control.StateSpace:
    """Pulse transfer function of a continuous SISO plant (D = 0) whose ZOH input is delayed by
    xi = m Ts + tau, from two python-control c2d's (the modified z-transform):
    x(k+1) = Phi x(k) + G0 u(k-m) + G1 u(k-m-1), G0 from c2d over Ts - tau, G1 = e^{A(Ts-tau)} (c2d
    over tau's B)."""
    m = int(math.floor(xi / Ts + 1e-12))
    tau = xi - m * Ts
    if tau < 1e-12 * Ts:
        Pd = control.c2d(Pc, Ts, "zoh")
    else:
        s1, s2 = control.c2d(Pc, Ts - tau, "zoh"), control.c2d(Pc, tau, "zoh")
        Phi, G0, G1 = s1.A @ s2.A, s1.B, s1.A @ s2.B
        n = Phi.shape[0]
        A = np.block([[Phi, G1], [np.zeros((1, n)), np.zeros((1, 1))]])
        B = np.vstack([G0, [[1.0]]])
        C = np.hstack([Pc.C, [[0.0]]])
        Pd = control.ss(A, B, C, [[0.0]], Ts)
    if m:
        Pd = Pd * control.tf([1.0], [1.0] + [0.0] * m, Ts)
    return Pd


def _rho(Pc, Cz, Ts, xi):
    cl = control.feedback(Cz * _delayed_zoh(Pc, Ts, xi), 1)
    return float(np.max(np.abs(control.poles(cl))))


def _margin(rho, step, top):
    """First delay where rho reaches 1: a scan, then Brent."""
    prev = 0.0
    x = step
    while x <= top:
        if rho(x) >= 1:
            return optimize.brentq(lambda t: rho(t) - 1, prev, x, xtol=1e-12)
        prev, x = x, x + step
    return math.inf


def _pid_z(kp, ki, kd, Ts, N=None):
    """The pid block's documented law as a pulse transfer function (backward integral):
    u = kp e + ki Ts z/(z - 1) e + D, D = kd (1 - z^-1)/Ts e, or with the filter N
    D(k) = (D(k-1) + kd N (e(k) - e(k-1)))/(1 + N Ts)."""
    z = control.tf([1, 0], [1], Ts)
    C = kp + ki * Ts * z / (z - 1)
    if kd:
        C = C + (kd * (1 - z ** -1) / Ts if N is None else kd * N * (z - 1) / ((1 + N * Ts) * z - 1))
    return C


def _loop(path, overrides=None, at="initial"):
    system, lay, op = operating_point(path, overrides, at)
    return linearize_loop(system, lay, op, overrides=overrides)


LOOP_TEXT = """
name: loop
simulation: {{duration: 10.0, max_step: 0.002}}
blocks:
  setpoint: {{type: step, step_time: 0.0, final: 1.0}}
  ctrl: {ctrl}
  cdelay: {{type: computing_delay, sample_time: {Ts}, delay: 0.0}}
  plant: {{type: transfer_function, num: {num}, den: {den}}}
connections:
  - setpoint.y -> ctrl.r
  - plant.y -> ctrl.y
  - ctrl.u -> cdelay.u
  - cdelay.y -> plant.u
"""


# --------------------------------------------------------------------------- the example


def test_mass_spring_damper_margin_and_cross_check(tmp_path, capsys):
    """`coordsim report` on the bundled example: the exact sampled-data margin within 1 % of
    python-control on the hand-derived loop 1/(s^2 + 2 s + 4) under the pid block's PI, the
    cross-check agrees with simulation, and the console names the analysed model."""
    Ts = 0.05
    Pc = control.ss(control.tf([1.0], [1.0, 2.0, 4.0]))
    Cz = _pid_z(4.0, 4.0, 0.0, Ts)
    ref = _margin(lambda x: _rho(Pc, Cz, Ts, x), Ts / 10, 40 * Ts)
    rc = cli_main(["report", str(MSD), "-o", str(tmp_path / "out"), "--executor", "inline"])
    out = capsys.readouterr().out
    assert rc == 0
    line = next(ln for ln in out.splitlines() if "exact sampled-data delay margin" in ln)
    got = float(line.split(":")[1].split("ms")[0]) * 1e-3
    assert got == pytest.approx(ref, rel=1e-2)
    model = next(ln for ln in out.splitlines() if ln.strip().startswith("model:"))
    for part in ("broken at cdelay.y", "plant (transfer_function)", "pi (pid, Ts 50 ms)", "operating point"):
        assert part in model
    assert "cross-check: simulation and analysis agree on 2 of 2 checks" in out
    md = (tmp_path / "out" / "report.md").read_text()
    assert "### Analysed models" in md and "Eq. 8.17/8.21 not shown" in md
    import json
    models = json.loads((tmp_path / "out" / "models.json").read_text())["PI on the mass-spring-damper"]
    assert models["break_at"] == "cdelay.y" and set(models["blocks"]) == {"pi", "hold", "plant"}
    G = models["discrete_open_loop_G"]
    Gd = control.ss(G["A"], G["B"], G["C"], G["D"], G["dt"])
    Lref = Cz * control.c2d(Pc, Ts, "zoh")                # the hand-derived loop without delay
    for w in (0.5, 3.0, 30.0):
        zz = np.exp(1j * w * Ts)
        assert complex(-Gd(zz)) == pytest.approx(complex(Lref(zz)), rel=1e-8)
    # the report's own figure, unrounded, is much closer than the 1 % asked
    loop = _loop(MSD)
    assert loop_figures(loop)["sampled"].value == pytest.approx(ref, rel=1e-8)


def test_breaking_at_the_controllers_output_gives_the_same_margin(write_text):
    """Without the computing_delay block, the loop broken at the controller's held output (the
    delay then analysed where the element would be) has the same margins; with the element on
    the loop, breaking elsewhere is refused."""
    a = loop_figures(_loop(MSD))
    text = MSD.read_text().replace("  - hold.y -> cdelay.u\n  - cdelay.y -> plant.u\n", "  - hold.y -> plant.u\n")
    text = text.replace("  cdelay: {type: computing_delay, sample_time: 0.05, delay: 0.02}\n", "")
    text = text.replace("log: [setpoint.y, plant.y, pi.u, cdelay.y]", "log: [setpoint.y, plant.y, pi.u]")
    text = text.split("analysis:")[0]
    path = write_text(text, "no_element.yaml")
    system, lay, op = operating_point(path)
    b = linearize_loop(system, lay, op, "hold.y")
    assert b.source == ("hold", "y") and b.break_at == ("hold", "y")
    fb = loop_figures(b)
    for key in ("sampled", "continuous", "gain_margin", "phase_margin"):
        assert fb[key].value == pytest.approx(a[key].value, rel=1e-9), key
    system, lay, op = operating_point(MSD)
    with pytest.raises(Exception, match="the computing_delay 'cdelay' lies on the loop"):
        linearize_loop(system, lay, op, "hold.y")


# --------------------------------------------------------------------------- the seed's arm


def _double_integrator_rho(kp, kd, Ts, xi):
    """The computed-torque joint q'' = u(t - xi), u(k) = -(kp q(k) + kd q'(k)), by hand: the ZOH
    of a double integrator over an interval t is Phi = [[1, t], [0, 1]], Gamma = [t^2/2, t]."""
    m = int(math.floor(xi / Ts + 1e-12))
    tau = xi - m * Ts
    Phi = np.array([[1.0, Ts], [0.0, 1.0]])
    gam = lambda t: np.array([[t * t / 2], [t]])
    a = Ts - tau
    G0 = gam(a)
    G1 = np.array([[1.0, a], [0.0, 1.0]]) @ gam(tau)
    K = np.array([[kp, kd]])
    nd = m + 1                                          # u(k-1) ... u(k-m-1)
    N = 2 + nd
    A = np.zeros((N, N))
    A[:2, :2] = Phi
    u_now = np.zeros((1, N)); u_now[0, :2] = -K
    # u applied over [kTs, kTs + tau): u(k-m-1); over the rest: u(k-m)
    src_after = u_now if m == 0 else np.eye(N)[[2 + m - 1]]
    src_before = np.eye(N)[[2 + m]]
    A[:2] += G0 @ src_after + G1 @ src_before
    A[2] = u_now
    for j in range(1, nd):
        A[2 + j] = np.eye(N)[2 + j - 1]
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def test_ch8_arm_margins_are_those_of_table_8_1_gains():
    """The ch8 diagram's three loops (linearised arm and servo, gravity off) give the margins of
    the hand-derived double integrator under PD: 53.02 / 18.27 / 6.77 ms."""
    spec = rp.read_analysis(CH8)
    Ts = 0.01
    got = []
    for lp, (kp, kd) in zip(spec.loops, ((157.90, 18.85), (986.96, 47.12), (3947.84, 94.25))):
        figs = rp.loop_margins(lp, str(CH8))
        ref = _margin(lambda x: _double_integrator_rho(kp, kd, Ts, x), Ts / 10, 20 * Ts)
        assert figs["sampled"].value == pytest.approx(ref, rel=1e-7)
        np.testing.assert_allclose(lp.linear.seed_model["kp"], [kp, kp], rtol=1e-9)
        np.testing.assert_allclose(lp.linear.seed_model["kd"], [kd, kd], rtol=1e-9)
        assert figs["first_order"].value == pytest.approx(min(kd / kp, 1 / kd), rel=1e-9)
        assert not figs["first_order"].exact
        got.append(round(figs["sampled"].value * 1e3, 2))
    assert got == [53.02, 18.27, 6.77]


# --------------------------------------------------------------------------- three more loops


def test_first_order_plant_under_discrete_p(write_text):
    """1/(0.5 s + 1) under u = K (r - y) at Ts = 0.1: the closed-loop polynomial by hand,
    z^(m+1) (z - a) + K (g0 z + g1) with a = e^(-Ts/T), g0 = 1 - e^(-(Ts - tau)/T),
    g1 = e^(-(Ts - tau)/T) - a; the gain margin against control.stability_margins."""
    T, K, Ts = 0.5, 3.0, 0.1
    path = write_text(LOOP_TEXT.format(ctrl=f"{{type: pid, sample_time: {Ts}, kp: {K}}}", Ts=Ts,
                                       num="[1.0]", den=f"[{T}, 1.0]"))
    a = math.exp(-Ts / T)

    def rho(xi):
        m = int(math.floor(xi / Ts + 1e-12))
        tau = xi - m * Ts
        g0 = 1 - math.exp(-(Ts - tau) / T)
        g1 = math.exp(-(Ts - tau) / T) - a
        p = np.polyadd(np.polymul([1.0] + [0.0] * (m + 1), [1.0, -a]), K * np.array([g0, g1]))
        return float(np.max(np.abs(np.roots(p))))

    figs = loop_figures(_loop(path))
    assert figs["sampled"].value == pytest.approx(_margin(rho, Ts / 10, 30 * Ts), rel=1e-7)
    # the loop crosses -1 at z = -1 (the Nyquist frequency): L(-1) = -K (1 - a)/(1 + a)
    assert figs["gain_margin"].value == pytest.approx((1 + a) / (1 - a) / K, rel=1e-9)
    L = K * control.c2d(control.tf([1.0], [T, 1.0]), Ts, "zoh")
    assert complex(L(-1.0)).real == pytest.approx(-1 / figs["gain_margin"].value, rel=1e-9)


def test_plant_under_pid_with_a_filtered_derivative(write_text):
    """1/(s (s + 1)) under the pid block's PID with a derivative filter: python-control on the
    hand-written loop, at delays through several samples."""
    Ts, kp, ki, kd, N = 0.05, 2.0, 0.5, 1.0, 20.0
    ctrl = f"{{type: pid, sample_time: {Ts}, kp: {kp}, ki: {ki}, kd: {kd}, N: {N}}}"
    path = write_text(LOOP_TEXT.format(ctrl=ctrl, Ts=Ts, num="[1.0]", den="[1.0, 1.0, 0.0]"))
    loop = _loop(path)
    Pc = control.ss(control.tf([1.0], [1.0, 1.0, 0.0]))
    Cz = _pid_z(kp, ki, kd, Ts, N)
    for xi in (0.0, 0.013, 0.05, 0.137):
        assert loop.rho(xi) == pytest.approx(_rho(Pc, Cz, Ts, xi), rel=1e-8)
    figs = loop_figures(loop)
    ref = _margin(lambda x: _rho(Pc, Cz, Ts, x), Ts / 10, 40 * Ts)
    assert figs["sampled"].value == pytest.approx(ref, rel=1e-7)
    pm = control.stability_margins(Cz * control.c2d(Pc, Ts, "zoh"))[1]
    assert figs["phase_margin"].value == pytest.approx(pm, rel=1e-6)
    assert not figs["continuous"].exact            # the discrete PID has dynamics: Tustin equivalent


MULTIRATE = """
name: multirate_loop
simulation: {{duration: 10.0, max_step: 0.002}}
blocks:
  setpoint: {{type: constant, value: 0.0}}
  sensor: {{type: discrete_ss, sample_time: {h}, A: [[{a}]], B: [[{b}]], C: [[{a}]], D: [[{b}]]}}
  ctrl: {{type: pid, sample_time: {T}, kp: {K}}}
  cdelay: {{type: computing_delay, sample_time: {T}, delay: 0.0}}
  plant: {{type: transfer_function, num: [1.0], den: [1.0, 1.0]}}
connections:
  - setpoint.y -> ctrl.r
  - plant.y -> sensor.u
  - sensor.y -> ctrl.y
  - ctrl.u -> cdelay.u
  - cdelay.y -> plant.u
"""


def test_multirate_loop_controller_at_twice_the_sensors_sample_time(write_text):
    """A continuous 1/(s + 1) sampled by a discrete low-pass filter at h, under a P controller
    at T = 2 h: the closed loop over one controller period written out by hand (two filter
    samples, the delayed switch in the first or the second tick)."""
    h, T, K, al = 0.05, 0.1, 15.0, 0.6
    be = 1 - al
    path = write_text(MULTIRATE.format(h=h, T=T, K=K, a=al, b=be))
    loop = _loop(path)
    assert (loop.P, loop.NE, loop.h) == (2, 2, h)
    Phi = lambda t: math.exp(-t)
    Gam = lambda t: 1 - math.exp(-t)

    def rho(xi):
        # state [x(jT), f(2j), w(j-1)] -> [x((j+1)T), f(2j+2), w(j)]; y_s = a f + b x; w = -K y_s
        w_row = np.array([-K * be, -K * al, 0.0])          # w(j) from the state at jT
        x0, f0, wm = np.eye(3)
        if xi < h:
            x1 = Phi(h) * x0 + Phi(h - xi) * Gam(xi) * wm + Gam(h - xi) * w_row
            x2 = Phi(h) * x1 + Gam(h) * w_row
        else:
            x1 = Phi(h) * x0 + Gam(h) * wm
            x2 = Phi(h) * x1 + Phi(T - xi) * Gam(xi - h) * wm + Gam(T - xi) * w_row
        f1 = al * f0 + be * x0
        f2 = al * f1 + be * x1
        M = np.vstack([x2, f2, w_row])
        return float(np.max(np.abs(np.linalg.eigvals(M))))

    for xi in (0.0, 0.02, 0.05, 0.071):
        assert loop.rho(xi) == pytest.approx(rho(xi), rel=1e-9)
    figs = loop_figures(loop, xi_max=T * 0.999)
    ref = _margin(rho, T / 100, T * 0.999)
    assert math.isfinite(ref) and figs["sampled"].value == pytest.approx(ref, rel=1e-7)


@pytest.mark.parametrize("dt", [0.01, 0.005])
def test_a_finer_base_tick_gives_the_same_margins(dt):
    """With simulation.dt below the loop's sample time the model is periodic over Ts / dt ticks;
    the loop is the same, and so are its margins."""
    a = loop_figures(_loop(MSD))
    loop = _loop(MSD, {"simulation.dt": dt})
    assert loop.P == round(0.05 / dt) and loop.h == pytest.approx(dt)
    b = loop_figures(loop)
    for key in ("sampled", "gain_margin", "phase_margin"):
        assert b[key].value == pytest.approx(a[key].value, rel=1e-9), key
