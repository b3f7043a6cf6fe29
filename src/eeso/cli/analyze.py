"""``eeso analyze``: eigenvalues, Lyapunov solutions, the paper's bounds beside the L1 bound."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import click
import numpy as np

from eeso._io import json_ready
from eeso.cli.common import (
    EXIT_DIVERGED,
    backend_option,
    controller_option,
    fail,
    out_option,
    progress_option,
    scenario_from_cli,
    scenario_options,
    write_atomic,
)
from eeso.cli.outputs import OutFolder
from eeso.controllers import CONTROLLERS
from eeso.scenario import ScenarioError, parse_value


def _fmt_eig(eig: Any) -> str:
    items = []
    for z in np.asarray(eig):
        if abs(z.imag) < 1e-6 * max(1.0, abs(z)):
            items.append(f"{z.real:.5g}")
        elif z.imag > 0:
            items.append(f"{z.real:.5g}±{z.imag:.4g}j")
    return ", ".join(items)


def _weight(text: str | None, name: str) -> Any:
    if text is None:
        return 1.0
    value = parse_value(text)
    if isinstance(value, str):
        fail(f"{name}: expected a number, a list of numbers or a matrix (TOML); got {text!r}")
    return value


def certificate_text(d: dict[str, Any]) -> list[str]:
    """Lines of the certificate and the margins of an analysis dictionary."""
    cert, marg = d.get("certificate"), d.get("margins")
    lines: list[str] = []
    if cert is not None:
        handover = cert["region"].get("handover_time") or 0.0
        lines.append(
            "certificate (computed without simulating):"
            if handover == 0.0
            else f"certificate (from the model's state at the handover, t = {handover:g} s):"
        )
        if cert["certified"]:
            reg = cert["region"]
            lines.append(
                f"  CERTIFIED: |e| <= {cert['ultimate_bound']:.4g} m for t >= "
                f"{reg['steady_from']:g} s (limit {reg['asymptotic_bound']:.4g} m); region: "
                f"|e| <= {reg['e_max']:.3g} m, |e'| <= {reg['e_dot_max']:.3g} m/s, heading "
                f"error <= {reg['heading_error_max']:.3g} rad, |U| <= {reg['u_max']:.3g} m/s^2"
            )
        else:
            bound = cert["ultimate_bound"]
            extra = "" if bound is None else f" (region bound {bound:.4g} m)"
            lines.append(f"  not certified{extra}: {cert['reason']}")
        rho = cert["region"].get("linearised_spectral_radius")
        if rho is not None:
            lines.append(f"  loop linearised about the reference: spectral radius {rho:.6f}")
        lines += [f"  - {a}" for a in cert["assumptions"]]
    if marg is not None:
        if marg["delay_margin_samples"] is None:
            lines.append(f"margins: none ({marg['reason']})")
        else:
            lo, hi = marg["gain_margin"]
            lines.append(
                f"margins (linearised loop): delay {marg['delay_margin_samples']} samples "
                f"(sensor.delay_samples); gain on the applied torque {lo:.4g} to {hi:.4g} "
                "(e.g. controller.model.r / robot.r)"
            )
    return lines


def report_text(d: dict[str, Any]) -> str:
    """The human-readable report of an :meth:`Analysis.to_dict` dictionary."""
    g = d["gains"]
    obs = (
        f"w_o = {g['observer_bandwidth']:.5g} rad/s, damping {g['observer_damping']:.4g}"
        if g["observer_bandwidth"] is not None
        else "explicit beta gains"
    )
    lines = [
        f"controller {d['controller']}: observer {obs}; "
        f"kp = {g['kp']:g}, kd = {g['kd']:g} (w_c = {g['controller_bandwidth']:.5g} rad/s, "
        f"damping {g['controller_damping']:.4g})",
        "",
        "stability (all Hurwitz / Schur):",
        f"  A_o (eq. 23)  eigenvalues {_fmt_eig(np.array([complex(*z) for z in d['A_o']['eigenvalues']]))}",
        f"  A_c (eq. 35)  eigenvalues {_fmt_eig(np.array([complex(*z) for z in d['A_c']['eigenvalues']]))}",
        "  combined [[A_c, B_u], [0, A_o]]: slowest decay rate "
        f"{-max(z[0] for z in d['combined']['eigenvalues']):.5g} 1/s",
        f"  sampled loop (Ts = {d['sampled_loop']['sample_period']:g} s): spectral radius "
        f"{d['sampled_loop']['spectral_radius']:.6f} < 1",
        "",
    ]
    for key, eq, w in (("M", "24", "P"), ("N", "36", "Q")):
        s = d[key]
        lines.append(
            f"{key} (eq. {eq}, {w} = {'I' if np.allclose(s['weight'], np.eye(len(s['weight']))) else 'given'}): "
            f"lambda_min {s['lambda_min']:.6g}, lambda_max {s['lambda_max']:.6g}, "
            f"max|A^T {key} + {key} A + {w}| = {s['identity_residual']:.2e}"
        )
    lines.append("")
    cert_lines = certificate_text(d)
    if cert_lines:
        lines += [*cert_lines, ""]
    if d["h_bar"] is None:
        lines.append(f"h_bar: {d['h_bar_source']}; no bounds")
        return "\n".join(lines)
    what = "d/dt (D - r'')" if d["controller"] == "eeso" else "D'"
    lines.append(f"h_bar = sup|{what}|_2 = {d['h_bar']:.6g} m/s^3 ({d['h_bar_source']})")
    if d["r_ddot_bar"] is not None:
        lines.append(
            f"r''_bar = sup|r''|_2 = {d['r_ddot_bar']:.6g} m/s^2 (eso: r'' enters the loop directly)"
        )
    pb = d["paper_bounds"]
    lines += [
        f"paper (a = {pb['a']:g}, b = {pb['b']:g}): |e_o| <= {pb['observer_error']:.4g} (44), "
        f"|e_c| <= {pb['control_error']:.4g} (45), gamma1 = {pb['gamma1']:.4g}, gamma2 = {pb['gamma2']:.4g} 1/s",
        "L1 gains to e: " + ", ".join(f"{k} {v:.6g}" for k, v in d["l1_gains"].items()),
        "",
        f"{'steady-state tracking error':30s} {'[m]':>12s} {'/ simulated':>12s}",
    ]
    sim = d["simulated"]
    r = d["ratios"]
    if sim is not None:
        if sim["diverged"]:
            lines.append(f"{'simulated':30s} DIVERGED at t = {sim['diverged_at']:.3f} s")
        else:
            lines.append(f"{'simulated max':30s} {sim['max_error']:12.4e} {1.0:12.3g}")

    def ratio(key: str) -> str:
        return "" if r[key] is None else f"{r[key]:12.3g}"

    lines += [
        f"{'L1 bound, loop as simulated':30s} {d['l1_bound']:12.4e} {ratio('l1_over_simulated')}",
        f"{'L1 bound, continuous time':30s} {d['l1_bound_continuous']:12.4e} "
        f"{ratio('l1_continuous_over_simulated')}",
        f"{'paper bound (47)':30s} {pb['tracking_error']:12.4e} {ratio('paper_over_simulated')}",
        f"paper bound / L1 bound = {r['paper_over_l1']:.3g}",
    ]
    sampled = d["l1_bound_sampled"]
    if sampled is not None:
        ts = d["sampled_loop"]["sample_period"]
        parts = ", ".join(f"{k} {v:.3g}" for k, v in sampled["parts"].items())
        lines.append(
            f"  (sampled at Ts = {ts:g} s, {d['observer_discretisation']} observer, torque held; "
            f"parts [m]: {parts})"
        )
    lines += ["", "the loop-as-simulated bound (a posteriori: read from this run) assumes:"]
    lines += [f"  - {a}" for a in d["assumptions"]["l1_bound"]]
    violations = d["assumptions"]["violations"]
    if violations:
        lines.append("NOT A BOUND for this scenario, which breaks the assumptions:")
        lines += [f"  ! {v}" for v in violations]
    else:
        lines.append("this scenario meets every assumption")
    return "\n".join(lines)


def write_bode(an: Any, sc: Any, path: Path) -> None:
    """Bode plot (dB and phase, x channel) of ``D -> e`` and ``r'' -> e`` for the EESO and the ESO."""
    from eeso.analysis.frequency import transfer
    from eeso.analysis.l1 import error_system
    from eeso.plotting.maps import bode, save

    omega = np.logspace(-2, 3, 400)
    b1, b2, b3 = sc.observer.gains()

    def channel(ctrl: str, name: str) -> Any:
        g = transfer(
            error_system(ctrl, b1, b2, b3, sc.controller.kp, sc.controller.kd), name, omega
        )
        return g[:, 0, 0] * (1j * omega if name == "h" else 1.0)  # e / D = s G_h(s)

    d_e = channel("eeso", "h")
    curves = {
        "EESO, D -> e (= ESO, ESO-ff)": (omega, d_e, "eeso"),
        "EESO, r'' -> e (same magnitude, opposite sign)": (omega, -d_e, "eeso"),
        "ESO, r'' -> e (no feed-forward)": (omega, channel("eso", "r_ddot"), "eso"),
    }
    fig = bode(curves, title="disturbance -> tracking error (ESO-ff cancels r'')")
    write_atomic(path, lambda p: save(fig, p))


@click.command()
@scenario_options
@controller_option(
    "Error system to analyse (default: controller.type of the scenario). The bounds, "
    "the certificate and the margins hold for the linear methods (eeso, eso, eso-ff); for "
    "another method it says that it is not linear instead of printing them.",
    lambda: sorted(n for n, m in CONTROLLERS.items() if m.embeddable),
)
@click.option("--json", "as_json", is_flag=True, help="Print the analysis as JSON.")
@click.option(
    "--h-bar",
    "h_bar",
    type=float,
    default=None,
    help="Bound on |h|_2 (Assumption 2); default: estimated from a simulation of the scenario.",
)
@click.option(
    "--a",
    "a",
    type=float,
    default=0.5,
    show_default=True,
    help="Constant a of eq. (29), in (0, 1).",
)
@click.option(
    "--b",
    "b",
    type=float,
    default=0.5,
    show_default=True,
    help="Constant b of eq. (39), in (0, 1).",
)
@click.option(
    "--P",
    "p_text",
    default=None,
    metavar="TOML",
    help="Weight P of eq. (24): scalar, 6 values or 6x6 (default I).",
)
@click.option(
    "--Q",
    "q_text",
    default=None,
    metavar="TOML",
    help="Weight Q of eq. (36): scalar, 4 values or 4x4 (default I).",
)
@click.option(
    "--no-sim",
    is_flag=True,
    help="Do not simulate (then --h-bar is required; the certificate is then built from the "
    "scenario's start only, without the model's transient up to a handover time).",
)
@click.option(
    "--match",
    "match",
    is_flag=True,
    help="Matched performance: tune eso and eso-ff (controller bandwidth, observer bandwidth) "
    "to reach the EESO's steady max error and compare energy and peak torque.",
)
@click.option(
    "--match-target",
    "match_target",
    type=float,
    default=None,
    metavar="METRES",
    help="Steady max error for --match (default: the EESO's with the scenario's gains).",
)
@click.option(
    "--tradeoff",
    is_flag=True,
    help="Trade-off front: eeso, eso and eso-ff over observer and controller bandwidths "
    "(x0.5 to x4), steady error against noise gain and steady torque RMS with 1 mm / 1 mrad "
    "noise on the measured pose (with --out: tradeoff.png).",
)
@out_option("Write analysis.json and bode.png (|D -> e|, |r'' -> e| for EESO and ESO) here.")
@backend_option()
@progress_option
def analyze(
    *,  # click passes every option by name
    scenario: str | None,
    sets: tuple[str, ...],
    controller: str | None,
    as_json: bool,
    h_bar: float | None,
    a: float,
    b: float,
    p_text: str | None,
    q_text: str | None,
    no_sim: bool,
    match: bool,
    match_target: float | None,
    tradeoff: bool,
    out: str | None,
    backend: str,
    no_progress: bool,
) -> None:
    """Stability and bounds of SCENARIO's gains (default: the paper scenario).

    Reports the eigenvalues of A_o (eq. 23), A_c (eq. 35), the combined error system and
    the sampled loop as simulated; M, N solving eqs. (24), (36); the paper's bounds
    (31), (41), (44)-(47); and the L1 (peak-to-peak) bound of the linear tracking-error
    system, beside the simulated steady-state maximum error and the ratios.

    l1_bound bounds the loop as simulated (sampled controller, torque held, the
    observer's euler/zoh discretisation, plus the error between samples);
    l1_bound_continuous is the continuous-time one. Both list their assumptions;
    the report says when the scenario breaks one (a binding actuator limit, a
    mismatched [controller.model], sensor noise, ...).

    --match adds the matched-performance comparison: the gains with which eso and
    eso-ff reach the EESO's steady max error, and their energy and peak torque.
    --tradeoff adds the trade-off front (docs/reproduction.md): steady error against
    noise gain and steady torque RMS over observer and controller bandwidths.

    Exit status 0 on success, 2 on bad input or unstable gains (the message names the
    eigenvalue), 3 if the simulation diverged.
    """
    from eeso.analysis.report import analyze as run_analysis

    sc = scenario_from_cli(scenario, sets)
    for opt, value in (("--a", a), ("--b", b)):
        if not 0.0 < value < 1.0:
            fail(f"{opt}: a number in (0, 1) (open interval); got {value:g}")
    if no_sim and h_bar is None:
        fail("--no-sim needs --h-bar (there is no simulation to estimate h_bar from)")
    if h_bar is not None and not (np.isfinite(h_bar) and h_bar >= 0.0):
        fail(f"--h-bar must be finite and >= 0; got {h_bar}")
    if match_target is not None and not match:
        fail("--match-target needs --match")
    if match_target is not None and not (np.isfinite(match_target) and match_target > 0.0):
        fail(f"--match-target must be finite and > 0 (metres); got {match_target}")
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        fail(f"--out: {out} exists and is not a directory")
    from eeso.analysis.l1 import OBSERVER_CONTROLLERS

    name = controller or sc.controller.type
    if name not in OBSERVER_CONTROLLERS:
        # not a linear method: nothing to bound, and the certificate says so
        from eeso.analysis.certificate import certify
        from eeso.analysis.margins import margins

        d0 = {
            "controller": name,
            "certificate": certify(sc, name).to_dict(),
            "margins": margins(sc, name).to_dict(),
        }
        click.echo(json.dumps(d0, indent=2) if as_json else "\n".join(certificate_text(d0)))
        return
    try:
        an = run_analysis(
            sc,
            controller=controller,
            h_bar=h_bar,
            a=a,
            b=b,
            p=_weight(p_text, "--P"),
            q=_weight(q_text, "--Q"),
            simulate=not no_sim,
            backend=backend,
        )
        matched = None
        if match:
            from eeso.analysis.matching import match_performance

            matched = match_performance(sc, target=match_target)
        front = None
        if tradeoff:
            from eeso.analysis.tradeoff import tradeoff_front

            front = tradeoff_front(sc, backend=backend)
    except (ValueError, ScenarioError) as err:
        fail(str(err))
    d = an.to_dict()
    if matched is not None:
        d["matched_performance"] = matched.to_dict()
    if front is not None:
        d["tradeoff"] = json_ready(front.to_dict())
    text = json.dumps(d, indent=2)
    if out is not None:  # staged: all files or none (this command replaces its own files)
        with OutFolder(out, force=True).staging() as stage:
            (stage / "analysis.json").write_text(text + "\n")
            write_bode(an, sc, stage / "bode.png")
            if front is not None:
                from eeso.analysis.tradeoff import plot_tradeoff

                plot_tradeoff(front).savefig(stage / "tradeoff.png", format="png", dpi=110)
    if as_json:
        click.echo(text)
    else:
        click.echo(report_text(d))
        if matched is not None:
            from eeso.analysis.matching import match_table_text

            click.echo("\n" + match_table_text(matched))
        if front is not None:
            from eeso.analysis.tradeoff import tradeoff_text

            click.echo("\n" + tradeoff_text(front))
    if d["simulated"] is not None and d["simulated"]["diverged"]:
        sys.exit(EXIT_DIVERGED)


__all__ = ["analyze", "report_text"]
