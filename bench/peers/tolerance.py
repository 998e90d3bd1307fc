"""Where the agreement tolerance comes from: how far each result is from a tighter one.

    bench/peers/.venv/bin/python bench/peers/tolerance.py --omnipbc target/release/omnipbc

For both paper scenarios it runs the SciPy peer at rtol 1e-10, 1e-11, 1e-12 and 1e-13 (atol
1e-14 below the default), and omnipbc's RK4 at 1 ms (the scenario), 0.5 ms and 0.25 ms, and
prints each one's largest relative difference from the SciPy result at rtol 1e-13 over the
contract metrics of size 1e-6 or more (compare.SIGNIFICANT), with the largest difference of
the contact switch instants. SciPy converging (rows 1e-10 to 1e-12) shows its own error; omnipbc
converging to the same value at fourth order (16 times per halving) shows that the difference
between the two is omnipbc's RK4 truncation error at 1 ms, not a modelling difference.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import compare  # noqa: E402
import nominal_scipy  # noqa: E402
import scenario as scn  # noqa: E402
import switched_scipy  # noqa: E402

CASES = (
    ("scenarios/paper-circle-nominal.toml", nominal_scipy),
    ("scenarios/paper-circle.toml", switched_scipy),
)


def difference(ref: dict, got: dict) -> tuple[float, float | None]:
    """(worst relative difference of the metrics >= 1e-6, worst switch-instant difference in s)."""
    result = compare.compare_metrics(ref, got, compare.ACCURATE)
    worst = compare.worst_relative_difference(result["rows"])
    switch = next(
        (r["abs_diff"] for r in result["rows"] if r["metric"] == "contact.switch_times_s"), None
    )
    return worst, switch


def omnipbc_at_step(binary: str, file: Path, step: str, work: Path) -> dict:
    text = file.read_text()
    if text.count("step = 0.001") != 1:
        raise SystemExit(f"{file}: expected one `step = 0.001` line to vary")
    variant = work / f"{file.stem}-{step}.toml"
    variant.write_text(text.replace("step = 0.001", f"step = {step}"))
    out = work / f"{file.stem}-{step}"
    subprocess.run(
        [binary, "run", str(variant), "--no-plots", "--out", str(out)],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return json.loads((out / "metrics.json").read_text())


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--omnipbc", required=True)
    args = ap.parse_args(argv)
    print(
        "| scenario | result | worst rel. diff from SciPy at rtol 1e-13 (metrics >= 1e-6) "
        "| switch instants |"
    )
    print("| --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory(prefix="omnipbc-peers-tol-") as tmp:
        for rel, module in CASES:
            file = ROOT / rel
            sc = scn.load(str(file))
            ref = module.run(sc, rtol=1e-13, atol=1e-14)
            rows = [
                (f"SciPy rtol {r:g}", module.run(sc, rtol=r, atol=a))
                for r, a in ((1e-10, 1e-12), (1e-11, 1e-14), (1e-12, 1e-14))
            ]
            rows += [
                (f"omnipbc RK4 h = {h} s", omnipbc_at_step(args.omnipbc, file, h, Path(tmp)))
                for h in ("0.001", "0.0005", "0.00025")
            ]
            for label, got in rows:
                worst, switch = difference(ref, got)
                sw = "" if switch is None else f"{switch:.1e} s"
                print(f"| {sc.name} | {label} | {worst:.1e} | {sw} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
