"""Tests of the peers and of the agreement check (python -m unittest discover bench/peers).

Expected values come from the paper's formulas and the documented model (docs/model.md), from
an identity (the per-wheel plant with equal contact radii is eq. 5), or from the two peers
checking each other; none from omnipbc. Each verdict the harness reports (`agree`,
`meets_claim`) has a test in which it comes out false.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import sys
import tempfile
import unittest
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import compare  # noqa: E402
import nominal_rk4  # noqa: E402
import nominal_scipy  # noqa: E402
import scenario as scn  # noqa: E402
import switched_scipy  # noqa: E402

NOMINAL = ROOT / "scenarios" / "paper-circle-nominal.toml"
SWITCHED = ROOT / "scenarios" / "paper-circle.toml"


class Variants:
    """Scenario files made from the examples by exact text substitutions (each must apply)."""

    def __init__(self):
        self._dir = tempfile.TemporaryDirectory(prefix="omnipbc-peers-test-")
        self._n = 0

    def make(self, base: Path, substitutions: dict[str, str]) -> scn.Scenario:
        text = base.read_text()
        for old, new in substitutions.items():
            if text.count(old) != 1:
                raise AssertionError(f"{base}: `{old}` occurs {text.count(old)} times, not once")
            text = text.replace(old, new)
        self._n += 1
        path = Path(self._dir.name) / f"variant-{self._n}.toml"
        path.write_text(text)
        return scn.load(str(path))

    def close(self):
        self._dir.cleanup()


# The nominal scenario shortened to 3 s with the heading ramp from 1 s (both regimes).
SHORT = {
    "duration = 30.0": "duration = 3.0",
    "start = 10.0": "start = 1.0",
    "windows = [[0.0, 10.0], [10.0, 30.0]]": "windows = [[0.0, 1.0], [1.0, 3.0]]",
}


class LoaderTest(unittest.TestCase):
    def setUp(self):
        self.v = Variants()

    def tearDown(self):
        self.v.close()

    def test_a_key_the_peers_do_not_model_is_refused_with_file_and_key(self):
        with self.assertRaises(scn.ScenarioError) as ctx:
            self.v.make(NOMINAL, {"gear_ratio = 185.7": "gear_ratio = 185.7\nvoltage_limit = 12.0"})
        msg = str(ctx.exception)
        self.assertIn("variant-1.toml", msg)
        self.assertIn("`robot.motor.voltage_limit`", msg)

    def test_another_controller_is_refused(self):
        with self.assertRaises(scn.ScenarioError) as ctx:
            self.v.make(NOMINAL, {'kind = "passivity"': 'kind = "pd-plus"'})
        self.assertIn("`controller.kind`", str(ctx.exception))
        self.assertIn("'pd-plus'", str(ctx.exception))

    def test_damping_from_the_speed_constant_matches_the_documented_values(self):
        # docs/model.md: D_xx = 145.247, D_thth = 10.653 at 328 rpm/V; 144.428, 10.593 at 330.
        for speed, d_xy, d_th in ((328.0, 145.247, 10.653), (330.0, 144.428, 10.593)):
            sc = self.v.make(NOMINAL, {"speed_constant = 328.0": f"speed_constant = {speed}"})
            self.assertAlmostEqual(1.5 * sc.beta1 / sc.beta2, d_xy, places=3)
            self.assertAlmostEqual(3.0 * sc.beta1 * sc.contact_radius**2 / sc.beta2, d_th, places=3)
            self.assertAlmostEqual(sc.back_emf, 60.0 / (2.0 * math.pi * speed), places=15)

    def test_heading_error_is_wrapped_to_minus_pi_exclusive_pi_inclusive(self):
        self.assertEqual(scn.wrap_angle(math.pi), math.pi)
        self.assertEqual(scn.wrap_angle(-math.pi), math.pi)
        self.assertAlmostEqual(scn.wrap_angle(1.5 * math.pi), -0.5 * math.pi, places=15)
        self.assertAlmostEqual(scn.wrap_angle(-0.25), -0.25, places=15)


class PeersTest(unittest.TestCase):
    def setUp(self):
        self.v = Variants()

    def tearDown(self):
        self.v.close()

    def test_plain_rk4_and_scipy_agree_on_eq_5(self):
        sc = self.v.make(NOMINAL, SHORT)
        rk4 = nominal_rk4.run(sc)
        ref = nominal_scipy.run(sc, rtol=1e-12, atol=1e-14)
        result = compare.compare_metrics(ref, rk4, compare.ACCURATE)
        self.assertTrue(result["agree"], result["problems"])
        self.assertEqual(rk4["samples"], 301)
        self.assertEqual([w["samples"] for w in rk4["windows"]], [101, 201])

    def test_per_wheel_plant_with_equal_contact_radii_is_eq_5(self):
        # With D_in = D_out = L_0 the per-wheel body equation divided by beta2 is eq. (3),
        # i.e. eq. (5) in the world frame: the switched peer must reproduce the nominal one
        # although its wheels still switch (between equal radii).
        l0 = "contact_radius = 0.1915"
        radii = {
            "contact_radius_inner = 0.147   # D_in, m\n": l0 + "\n",
            "contact_radius_outer = 0.236   # D_out, m\n": "",
        }
        nominal = self.v.make(NOMINAL, {**SHORT, **radii})
        wheels = self.v.make(SWITCHED, {**SHORT, **radii})
        a = nominal_scipy.run(nominal, rtol=1e-12, atol=1e-14)
        b = switched_scipy.run(wheels, rtol=1e-12, atol=1e-14)
        self.assertGreater(b["contact_switches"], 0)
        tight = compare.Tolerance(rel=1e-9, abs_=1e-12)
        result = compare.compare_metrics(
            a, {k: v for k, v in b.items() if "contact" not in k}, tight
        )
        self.assertTrue(result["agree"], result["problems"])

    def test_switched_contact_changes_the_result(self):
        # The check is not blind to the plant: the switched radii change the rotating part.
        sc_nom = self.v.make(NOMINAL, SHORT)
        sc_sw = self.v.make(SWITCHED, SHORT)
        a = nominal_scipy.run(sc_nom)
        b = switched_scipy.run(sc_sw)
        result = compare.compare_metrics(
            a, {k: v for k, v in b.items() if "contact" not in k}, compare.ACCURATE
        )
        self.assertFalse(result["agree"])


class SlidingTest(unittest.TestCase):
    """A wheel reaching its transition with v_inner < 0 < v_outer (docs/plant.md's sliding
    condition) is refused, not integrated as chattering.

    Wheel 3 drives along the body x axis, so its rim speed is V_x + L_3 theta'. Starting at
    phi_3 = 0 (the boundary between the outer cell below and the inner one above) with
    theta' = 1 rad/s and V_x = -0.19 m/s: on the inner contact (0.147 m) the rim speed is
    -0.043 m/s, which turns the wheel down onto the outer contact (0.236 m), where it is
    +0.046 m/s, back up: sliding. With V_x = -0.30 m/s both are negative: an ordinary switch.
    """

    def setUp(self):
        self.v = Variants()

    def tearDown(self):
        self.v.close()

    def start(self, vx: float) -> scn.Scenario:
        return self.v.make(
            SWITCHED,
            {
                "duration = 30.0": "duration = 0.1",
                "windows = [[0.0, 10.0], [10.0, 30.0]]": "windows = [[0.0, 0.1]]",
                "pose = [0.8, 0.0, 0.0]": f"pose = [0.8, 0.0, 0.0]\nvelocity = [{vx}, 0.0, 1.0]",
            },
        )

    def test_the_sliding_condition_stops_the_peer(self):
        with self.assertRaises(switched_scipy.SlidingError) as ctx:
            switched_scipy.run(self.start(-0.19))
        self.assertIn("wheel 3", str(ctx.exception))

    def test_outside_the_sliding_condition_the_wheel_switches_once(self):
        out = switched_scipy.run(self.start(-0.30))
        self.assertEqual(out["contact"]["switch_count"][2], 1)
        self.assertEqual(out["contact"]["switch_times_s"][2], [0.0])


class AgreementTest(unittest.TestCase):
    def setUp(self):
        self.v = Variants()
        self.sc = self.v.make(NOMINAL, SHORT)
        self.base = nominal_rk4.run(self.sc)

    def tearDown(self):
        self.v.close()

    def perturbed(self, key: str, factor: float) -> dict:
        out = {**self.base, "windows": [dict(w) for w in self.base["windows"]]}
        out[key] *= factor
        return out

    def test_identical_metrics_agree(self):
        self.assertTrue(compare.compare_metrics(self.base, self.base, compare.SAME_METHOD)["agree"])

    def test_a_difference_above_the_tolerance_disagrees_and_names_the_key(self):
        result = compare.compare_metrics(
            self.base, self.perturbed("max_heading_error_rad", 1 + 2e-6), compare.ACCURATE
        )
        self.assertFalse(result["agree"])
        self.assertEqual(len(result["problems"]), 1)
        self.assertIn("max_heading_error_rad", result["problems"][0])

    def test_a_difference_below_the_tolerance_agrees(self):
        result = compare.compare_metrics(
            self.base, self.perturbed("max_heading_error_rad", 1 + 5e-7), compare.ACCURATE
        )
        self.assertTrue(result["agree"], result["problems"])

    def test_the_papers_printed_damping_is_told_apart(self):
        # 330 rpm/V (the constant that reproduces the printed D) against 328 (the text's):
        # a 0.6 % change of D must be far outside the tolerance.
        other = self.v.make(NOMINAL, {**SHORT, "speed_constant = 328.0": "speed_constant = 330.0"})
        result = compare.compare_metrics(self.base, nominal_rk4.run(other), compare.ACCURATE)
        self.assertFalse(result["agree"])

    def test_contact_switches_must_match_in_number_count_and_instant(self):
        ref = {
            **self.base,
            "contact_switches": 2,
            "contact": {"switch_count": [1, 1, 0], "switch_times_s": [[0.5], [0.7], []]},
        }
        same = {
            **ref,
            "contact": {"switch_count": [1, 1, 0], "switch_times_s": [[0.5 + 5e-9], [0.7], []]},
        }
        self.assertTrue(compare.compare_metrics(ref, same, compare.ACCURATE)["agree"])
        late = {
            **ref,
            "contact": {"switch_count": [1, 1, 0], "switch_times_s": [[0.5 + 2e-8], [0.7], []]},
        }
        fewer = {**ref, "contact_switches": 1}
        moved = {
            **ref,
            "contact": {"switch_count": [2, 0, 0], "switch_times_s": [[0.5, 0.7], [], []]},
        }
        missing = {k: v for k, v in ref.items() if not k.startswith("contact")}
        for bad, what in (
            (missing, "contact_switches"),
            (late, "switch_times_s"),
            (fewer, "contact_switches"),
            (moved, "switch_count"),
        ):
            result = compare.compare_metrics(ref, bad, compare.ACCURATE)
            self.assertFalse(result["agree"], what)
            self.assertTrue(any(what in p for p in result["problems"]), result["problems"])


# A stand-in for the omnipbc binary: `run` writes $FAKE_METRICS as metrics.json, `sweep` writes
# a results.csv whose rows hold its max_translation_error_m.
FAKE_OMNIPBC = """#!{python}
import json, os, pathlib, sys
args = sys.argv[1:]
out = pathlib.Path(args[args.index("--out") + 1])
out.mkdir(parents=True)
metrics = json.loads(pathlib.Path(os.environ["FAKE_METRICS"]).read_text())
if args[0] == "run":
    (out / "metrics.json").write_text(json.dumps(metrics))
else:
    n = int(args[args.index("--set") + 1].rsplit(":", 1)[1])
    rows = [f"{{i}},{{metrics['max_translation_error_m']!r}}" for i in range(n)]
    (out / "results.csv").write_text("\\n".join(["run,max_translation_error_m", *rows]) + "\\n")
"""


def stand_in(test: unittest.TestCase, source: str, tag: str):
    """A temporary directory (removed after `test`) holding an executable stand-in for the
    omnipbc binary written from `source`: (the directory, its path, the binary's path)."""
    tmp = tempfile.TemporaryDirectory(prefix=f"omnipbc-peers-{tag}-")
    test.addCleanup(tmp.cleanup)
    work = Path(tmp.name)
    binary = work / "omnipbc"
    binary.write_text(source.format(python=sys.executable))
    binary.chmod(0o755)
    return tmp, work, binary


class CompareEndToEndTest(unittest.TestCase):
    """compare.py's exit status and JSON against a stand-in binary with chosen metrics."""

    def setUp(self):
        self.dir, self.work, self.binary = stand_in(self, FAKE_OMNIPBC, "e2e")
        self.metrics = nominal_rk4.run(scn.load(str(NOMINAL)))

    def run_compare(self, metrics: dict) -> tuple[int, dict, str]:
        """compare.main against the stand-in: (exit status, the JSON report, stderr)."""
        path = self.work / "metrics.json"
        path.write_text(json.dumps(metrics))
        report = self.work / "report.json"
        argv = ["--omnipbc", str(self.binary), "--quick", "--scenario", "paper-circle-nominal"]
        os.environ["FAKE_METRICS"] = str(path)
        err = io.StringIO()
        try:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
                code = compare.main([*argv, "--json", str(report)])
        finally:
            del os.environ["FAKE_METRICS"]
        return code, json.loads(report.read_text()), err.getvalue()

    def test_agreeing_metrics_exit_0(self):
        code, report, _ = self.run_compare(self.metrics)
        self.assertEqual(code, 0)
        self.assertTrue(report["agree"])
        self.assertEqual(
            [p["peer"] for p in report["cases"][0]["peers"]], ["plain-python-rk4", "scipy-dop853"]
        )

    def test_a_disagreeing_metric_exits_1_and_is_false_in_the_json(self):
        bad = {
            **self.metrics,
            "max_heading_error_rad": self.metrics["max_heading_error_rad"] * (1 + 1e-5),
        }
        code, report, err = self.run_compare(bad)
        self.assertEqual(code, 1)
        self.assertIn("DISAGREE paper-circle-nominal scipy-dop853: max_heading_error_rad", err)
        self.assertFalse(report["agree"])
        peers = report["cases"][0]["peers"]
        self.assertEqual([p["agreement"]["agree"] for p in peers], [False, False])


# A stand-in whose metrics move with the step as a fourth-order method's would:
# metric = 1 + K h^4, with K from $FAKE_K; with integrator = "held-gauss" as a sixth-order
# method's, 1 + K_G h^6 with K_G from $FAKE_KG.
FAKE_STEPPED = """#!{python}
import json, os, pathlib, sys, tomllib
args = sys.argv[1:]
out = pathlib.Path(args[args.index("--out") + 1])
out.mkdir(parents=True)
plant = tomllib.loads(pathlib.Path(args[1]).read_text())["plant"]
step = plant["step"]
if plant.get("integrator", "rk4") == "held-gauss":
    if os.environ["FAKE_KG"] == "refuse":  # a binary from before held-gauss
        print('error: s.toml: plant.integrator: found "held-gauss", expected one of '
              '"rk4", "dopri5"', file=sys.stderr)
        sys.exit(2)
    value = 1.0 + float(os.environ["FAKE_KG"]) * step**6
else:
    value = 1.0 + float(os.environ["FAKE_K"]) * step**4
metrics = {{"max_translation_error_m": value, "max_heading_error_rad": value}}
(out / "metrics.json").write_text(json.dumps(metrics))
"""


class StepChoiceTest(unittest.TestCase):
    """The timed step: the coarsest sample_time / n within 1e-6 of a ten times finer step."""

    def setUp(self):
        self.dir, self.work, self.binary = stand_in(self, FAKE_STEPPED, "step")
        self.sc = scn.load(str(NOMINAL))

    def choose(self, k: float, k_gauss: float | str = 1e30) -> dict:
        os.environ["FAKE_K"] = repr(k)
        os.environ["FAKE_KG"] = k_gauss if isinstance(k_gauss, str) else repr(k_gauss)
        try:
            return compare.choose_step(str(self.binary), str(NOMINAL), self.sc, self.work)
        finally:
            del os.environ["FAKE_K"]
            del os.environ["FAKE_KG"]

    def test_with_step_sets_the_plant_step_only(self):
        text = "[controller]\nstep = 3\n[plant]\nmodel = 'nominal'\nstep = 0.001  # s\n"
        out = compare.with_step(text, 0.0025)
        self.assertIn("[controller]\nstep = 3\n", out)
        self.assertIn("[plant]\nmodel = 'nominal'\nstep = 0.0025\n", out)
        with self.assertRaises(ValueError) as err:
            compare.with_step("[plant]\nintegrator = 'dopri5'\n", 0.001, "f.toml")
        self.assertIn("f.toml", str(err.exception))
        # The integrator line replaced, or added after the step where there is none.
        two = "[plant]\nintegrator = 'rk4'\nstep = 0.001\n[initial]\n"
        out = compare.with_step(two, 0.01, "f.toml", "held-gauss")
        self.assertEqual(out, '[plant]\nintegrator = "held-gauss"\nstep = 0.01\n[initial]\n')
        out = compare.with_step("[plant]\nstep = 0.001\n", 0.01, "f.toml", "held-gauss")
        self.assertEqual(out, '[plant]\nstep = 0.01\nintegrator = "held-gauss"\n')

    def test_the_coarsest_step_within_the_accuracy_is_chosen(self):
        # h = 10 ms: (1 - 1e-4) K h^4 = 1e-8 K; 5 ms: 6.2e-10 K. With K = 1e3 the first is
        # 1e-5 (too far), the second 6.2e-7 (within 1e-6). held-gauss (K_G = 1e30) never is.
        choice = self.choose(1e3)
        self.assertTrue(choice["equal_accuracy"])
        self.assertEqual((choice["integrator"], choice["step_s"]), ("rk4", 0.005))
        self.assertEqual([t["ok"] for t in choice["tried"]], [False] * 5 + [False, True])

    def test_held_gauss_is_tried_first_on_the_nominal_plant(self):
        # 10 ms: (1 - 1e-6) K_G h^6 = 1e-12 K_G, within 1e-6 for K_G = 1e5.
        choice = self.choose(1e3, 1e5)
        self.assertEqual((choice["integrator"], choice["step_s"]), ("held-gauss", 0.01))
        self.assertEqual([t["integrator"] for t in choice["tried"]], ["held-gauss"])
        self.assertIn('integrator = "held-gauss"', Path(choice["file"]).read_text())

    def test_a_binary_without_held_gauss_is_timed_with_rk4(self):
        choice = self.choose(1e3, "refuse")
        self.assertEqual((choice["integrator"], choice["step_s"]), ("rk4", 0.005))
        refused = [t for t in choice["tried"] if "refused" in t]
        self.assertEqual([t["integrator"] for t in refused], ["held-gauss"] * 5)

    def test_no_step_within_the_accuracy_falls_back_to_the_files(self):
        choice = self.choose(1e12)
        self.assertFalse(choice["equal_accuracy"])
        self.assertEqual((choice["integrator"], choice["step_s"]), ("rk4", self.sc.step))
        self.assertEqual(len(choice["tried"]), 10)


class ClaimTest(unittest.TestCase):
    def test_meets_claim(self):
        self.assertTrue(compare.meets_claim(300.0, 300.0))
        self.assertFalse(compare.meets_claim(299.9, 300.0))
        self.assertFalse(compare.meets_claim(float("nan"), 300.0))


if __name__ == "__main__":
    unittest.main()
