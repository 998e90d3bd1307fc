#!/usr/bin/env python3
"""The experiment's [10, 30] s errors under one changed assumption at a time (docs/validation.md,
"What would reproduce the paper's ordering").

Run from the repository root after `cargo build --release -p omnipbc-cli`:

    python3 docs/scripts/experiment_assumptions.py delay encoder friction deadzone pwm \
        backlash switch ideal combo

Each variant is scenarios/paper-experiment.toml with one edit, run with `omnipbc run
--no-plots`; `sim` is scenarios/paper-circle.toml (the switched simulation: ideal measurement,
no friction, backlash, dead zone or PWM) with the same switching rule and delay as the
variant. The ratios divide the experiment's errors against its odometry estimate (what the
paper's robot could plot) by the switched simulation's with no delay and the default rule,
except for the switching-rule table, whose simulation has the same rule.
"""
import json, math, os, re, subprocess, sys, tempfile

BIN = os.environ.get("OMNIPBC", "target/release/omnipbc")
EXP = open("scenarios/paper-experiment.toml").read()
SIM = open("scenarios/paper-circle.toml").read()
TMP = tempfile.mkdtemp(prefix="omnipbc-assumptions-")


def run(text, tag):
    path = os.path.join(TMP, tag + ".toml")
    out = os.path.join(TMP, "out-" + tag)
    open(path, "w").write(text)
    p = subprocess.run([BIN, "run", path, "--out", out, "--force", "--no-plots"],
                       capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{tag}: exit {p.returncode}: {p.stderr.strip()}")
    return json.load(open(os.path.join(out, "metrics.json")))


def window(m, estimate):
    src = m["estimate"] if estimate else m
    w = next(x for x in src["windows"] if x["start"] == 10.0)
    return w["max_translation_error_m"], w["max_heading_error_rad"]


def sub(text, pattern, repl):
    new, n = re.subn(pattern, repl, text, flags=re.M)
    assert n == 1, (pattern, n)
    return new


def delayed(text, d):
    return sub(text, r"^sample_time = 0\.01$", f"sample_time = 0.01\nactuation_delay = {d!r}")


def ideal(text):
    return text[: text.index("[measurement]")] + '[measurement]\nkind = "ideal"\n'


BASE = window(run(SIM, "sim"), False)
HEAD = ("| variant | estimate e_xy (mm) | estimate e_theta (mrad) | true e_xy (mm) | "
        "true e_theta (mrad) | sim e_xy (mm) | sim e_theta (mrad) | estimate / sim, xy | "
        "estimate / sim, theta |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |")


def row(label, exp, sim=None, base=None, measured_ideally=False):
    m = run(exp, "v")
    ex, et = window(m, not measured_ideally)
    tx, tt = window(m, False)
    sx, st = window(run(sim, "s"), False) if sim is not None else BASE
    bx, bt = base or BASE
    print(f"| {label} | {ex*1e3:.1f} | {et*1e3:.1f} | {tx*1e3:.1f} | {tt*1e3:.1f} | "
          f"{sx*1e3:.1f} | {st*1e3:.1f} | {ex/bx:.2f} | {et/bt:.2f} |", flush=True)


for part in sys.argv[1:]:
    print(f"\n{part}\n\n{HEAD}")
    if part == "delay":
        for d in [0.0, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.08, 0.1, 0.2, 0.3]:
            row(f"delay {d*1e3:g} ms", delayed(EXP, d), delayed(SIM, d))
    elif part == "encoder":
        for cpr in [500, 128, 32, 16]:
            for quad in ["true", "false"]:
                e = sub(EXP, r"^counts_per_revolution = 500$", f"counts_per_revolution = {cpr}")
                row(f"{cpr} lines, quadrature {quad}", sub(e, r"^quadrature = true$", f"quadrature = {quad}"))
    elif part == "friction":
        for c in [0.0, 0.001, 0.003, 0.006, 0.01, 0.02]:
            e = sub(EXP, r"^coulomb_torque = 0\.003 .*$", f"coulomb_torque = {c!r}")
            row(f"Coulomb {c*1e3:g} mN m, breakaway {1.5*c*1e3:g} mN m",
                sub(e, r"^breakaway_torque = 0\.0045 .*$", f"breakaway_torque = {1.5*c!r}"))
    elif part == "deadzone":
        for dz in [0.0, 0.15, 0.3, 0.5, 1.0]:
            row(f"dead zone {dz:g} V", sub(EXP, r"^dead_zone = 0\.15$", f"dead_zone = {dz!r}"))
    elif part == "pwm":
        for lv in [2000, 200, 50]:
            row(f"PWM {lv} levels", sub(EXP, r"^pwm_levels = 2000$", f"pwm_levels = {lv}"))
    elif part == "backlash":
        i, j = EXP.index("[plant.backlash]"), EXP.index("# The driver")
        row("no backlash", EXP[:i] + EXP[j:])
        for deg in [1.0, 3.0, 5.0]:
            row(f"backlash {deg:g} deg", sub(EXP, r"^width = 0\.01745 .*$", f"width = {math.radians(deg)!r}"))
    elif part == "switch":
        for name, ang in [("pi", math.pi), ("pi/2", math.pi / 2), ("2pi/3", 2 * math.pi / 3),
                          ("pi/3", math.pi / 3), ("2pi", 2 * math.pi)]:
            for ph in ["[0.0, 0.0, 0.0]", "[0.0, 1.0, 2.0]"]:
                def rule(t):
                    t = sub(t, r"^switch_angle = .*$", f"switch_angle = {ang!r}")
                    return sub(t, r"^contact_phase = .*$", f"contact_phase = {ph}")
                s = rule(SIM)
                row(f"switch_angle {name}, contact_phase {ph}", rule(EXP), s,
                    base=window(run(s, "b"), False))
    elif part == "ideal":
        # The experiment's drive, friction, backlash and delay, but the true pose measured
        # (an odometry that knew the contact radii, without Euler or encoder error): the
        # "estimate" columns are then the true pose.
        row("ideal measurement", ideal(EXP), measured_ideally=True)
        for d in [0.01, 0.02, 0.05]:
            row(f"ideal measurement, delay {d*1e3:g} ms", ideal(delayed(EXP, d)), measured_ideally=True)
        e = sub(EXP, r"^dead_zone = 0\.15$", "dead_zone = 0.0")
        e = sub(e, r"^coulomb_torque = 0\.003 .*$", "coulomb_torque = 0.0")
        e = sub(e, r"^breakaway_torque = 0\.0045 .*$", "breakaway_torque = 0.0")
        row("ideal measurement, no friction, no dead zone", ideal(e), measured_ideally=True)
    elif part == "combo":
        for dz in [0.15, 0.3, 0.5]:
            for d in [0.005, 0.02, 0.1]:
                e = sub(EXP, r"^dead_zone = 0\.15$", f"dead_zone = {dz!r}")
                row(f"dead zone {dz:g} V, delay {d*1e3:g} ms", delayed(e, d))
    else:
        sys.exit(f"unknown part {part}")
