#!/usr/bin/env python3
"""Compare every golden output of two omnipbc binaries number by number, and (with --write)
write the golden files from the new one.

The golden files hold outputs byte for byte. A change that only reorders floating-point
arithmetic (for speed) moves the last digits of many numbers; this script shows that it moves
nothing else: every field that is not a number is equal, every count is equal, and every
number agrees within a relative tolerance of its column's (or value's) scale. Only then does
--write replace the golden files, in their format (see README.md and tests/it/golden.rs).

    python3 crates/omnipbc-cli/tests/golden/roundoff.py --old OLD_BIN --new NEW_BIN [--write]

Exit status 0 when everything agrees within --tolerance, 1 otherwise (nothing is written).
"""

import argparse
import csv
import hashlib
import io
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[4]
GOLDEN = Path(__file__).resolve().parent
SCENARIOS = ROOT / "scenarios"
GOLDEN_RS = ROOT / "crates/omnipbc-cli/tests/it/golden.rs"


def rust_list(name):
    """The string items of `const NAME: &[&str] = &[...]` in golden.rs."""
    text = GOLDEN_RS.read_text()
    start = text.index(f"const {name}:")
    body = text[text.index("&[", start + len(name) + 4) : text.index("];", start)]
    return [s.split('"')[1] for s in body.split(",") if '"' in s]


def compared():
    text = GOLDEN_RS.read_text()
    line = next(l for l in text.splitlines() if l.startswith("const COMPARED:"))
    return line.split('"')[1]


def sweeps():
    """SWEEPS of golden.rs: (scenario, file, args)."""
    text = GOLDEN_RS.read_text()
    body = text[text.index("const SWEEPS:") :]
    body = body[: body.index("\n];")]
    out = []
    for block in body.split("(\n")[1:]:
        strings = [s for i, s in enumerate(block.split('"')) if i % 2 == 1]
        out.append((strings[0], strings[1], strings[2:]))
    return out


def run(binary, args):
    p = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{binary} {' '.join(map(str, args))}: exit {p.returncode}\n{p.stderr}")


def as_number(s):
    try:
        return float(s)
    except ValueError:
        return None


# Counts of the integrator's work, not of results: with --work-counts they may change (a
# change of method that takes fewer steps for the same results), and are listed.
WORK_KEYS = {"derivative_evaluations", "accepted_steps", "rejected_steps"}


class Report:
    def __init__(self, tolerance, atol, work_counts=False):
        self.tolerance = tolerance
        self.atol = atol
        self.work_counts = work_counts
        self.problems = []
        self.rows = []
        self.work = []

    def csv(self, label, old_text, new_text):
        old = list(csv.reader(io.StringIO(old_text)))
        new = list(csv.reader(io.StringIO(new_text)))
        if old[0] != new[0] or len(old) != len(new):
            self.problems.append(f"{label}: header or row count differs")
            return
        worst, worst_col, changed = 0.0, "", 0
        for j, name in enumerate(old[0]):
            col_old = [r[j] for r in old[1:]]
            col_new = [r[j] for r in new[1:]]
            nums = [as_number(x) for x in col_old]
            finite = [abs(x) for x in nums if x is not None and x == x and abs(x) != float("inf")]
            scale = max(finite, default=0.0)
            for a, b in zip(col_old, col_new):
                if a == b:
                    continue
                if self.work_counts and name in WORK_KEYS:
                    self.work.append(f"{label}: column {name}: {a} became {b}")
                    continue
                changed += 1
                x, y = as_number(a), as_number(b)
                if x is None or y is None or x != x or y != y or scale == 0.0:
                    self.problems.append(f"{label}: column {name}: {a!r} became {b!r}")
                    continue
                if abs(x - y) <= self.atol:
                    continue
                rel = abs(x - y) / scale
                if rel > worst:
                    worst, worst_col = rel, name
        self.rows.append((label, changed, worst, worst_col))
        if worst > self.tolerance:
            self.problems.append(f"{label}: column {worst_col} moved by {worst:.2e} of its scale")

    def json(self, label, old_text, new_text):
        worst = [0.0, ""]
        changed = [0]

        def walk(a, b, path):
            if isinstance(a, dict) and isinstance(b, dict):
                if list(a) != list(b):
                    self.problems.append(f"{label}: keys of {path or '/'} differ")
                for k in a:
                    if k in b:
                        walk(a[k], b[k], f"{path}.{k}")
            elif isinstance(a, list) and isinstance(b, list):
                if len(a) != len(b):
                    self.problems.append(f"{label}: {path}: length differs")
                for i, (x, y) in enumerate(zip(a, b)):
                    walk(x, y, f"{path}[{i}]")
            elif isinstance(a, bool) or isinstance(b, bool) or isinstance(a, int) and isinstance(b, int):
                if a != b and self.work_counts and path.rsplit(".", 1)[-1] in WORK_KEYS:
                    self.work.append(f"{label}: {path}: {a} became {b}")
                elif a != b:
                    self.problems.append(f"{label}: {path}: {a!r} became {b!r}")
            elif isinstance(a, (int, float)) and isinstance(b, (int, float)):
                if a != b:
                    changed[0] += 1
                    if abs(a - b) <= self.atol:
                        return
                    rel = abs(a - b) / max(abs(a), abs(b))
                    if rel > worst[0]:
                        worst[0], worst[1] = rel, path
            elif a != b:
                self.problems.append(f"{label}: {path}: {a!r} became {b!r}")

        walk(json.loads(old_text), json.loads(new_text), "")
        self.rows.append((label, changed[0], worst[0], worst[1]))
        if worst[0] > self.tolerance:
            self.problems.append(f"{label}: {worst[1]} moved by {worst[0]:.2e} relative to itself")


def sha(b):
    return hashlib.sha256(b).hexdigest()


def golden_csv(text, drop, commit):
    """timeseries.csv.sha256 of `text` with the columns `drop` removed (golden.rs's format)."""
    lines = text.split("\n")
    header = lines[0].split(",")
    keep = [h not in drop for h in header]
    kept = [
        ",".join(f for f, k in zip(line.split(","), keep) if k) if line else "" for line in lines
    ]
    body = "\n".join(kept)
    rows = [l.split(",") for l in kept[1:] if l]
    names = kept[0].split(",")
    out = [
        f"# timeseries.csv as `omnipbc run FILE --out DIR --no-plots` wrote it at commit {commit}",
        "# (the file is too large to keep; see golden.rs for how it is compared)",
        f"sha256 {sha(body.encode())}",
        f"rows {len(rows)}",
        f"header {kept[0]}",
    ]
    for j, n in enumerate(names):
        out.append(f"column {n} {sha(chr(10).join(r[j] for r in rows).encode())}")
    return "\n".join(out) + "\n"


def without_keys(text, keys):
    doc = json.loads(text)
    for path in keys:
        *parents, last = path.split(".")
        at = doc
        for p in parents:
            at = at.get(p) if isinstance(at, dict) else None
        if isinstance(at, dict):
            at.pop(last, None)
    # As serde_json writes it (`1e-6`, not Python's `1e-06`), so that a diff shows numbers only.
    return re.sub(r"e-0(\d)", r"e-\1", json.dumps(doc, indent=2)) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", required=True, type=Path)
    ap.add_argument("--new", required=True, type=Path)
    ap.add_argument("--tolerance", type=float, default=1e-9, help="relative (to the column's or the value's scale)")
    ap.add_argument(
        "--atol",
        type=float,
        default=1e-12,
        help="absolute: differences below it are round-off whatever their relative size "
        "(a residual of 1e-15 that becomes 2e-15; SI units: m, rad, V, J)",
    )
    ap.add_argument(
        "--work-counts",
        action="store_true",
        help="let the integrator's work counts (derivative_evaluations, accepted_steps, "
        "rejected_steps) change, and list them: for a change that takes fewer steps",
    )
    ap.add_argument("--write", action="store_true", help="write the golden files from --new")
    ap.add_argument("--commit", default="(see the commit that wrote this file)")
    a = ap.parse_args()
    rep = Report(a.tolerance, a.atol, a.work_counts)
    new_columns = rust_list("NEW_COLUMNS")
    new_keys = rust_list("NEW_METRICS_KEYS")
    kinds = compared()
    writes = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for scen in sorted(SCENARIOS.glob("*.toml")):
            stem = scen.stem
            outs = {}
            for tag, binary in (("old", a.old), ("new", a.new)):
                d = tmp / tag / stem
                run(binary, ["run", scen, "--out", d / "run", "--no-plots"])
                run(binary, ["compare", scen, "--out", d / "compare", "--no-plots", "--controllers", kinds])
                outs[tag] = d
            o, n = outs["old"], outs["new"]
            rep.csv(f"{stem}/timeseries.csv", (o / "run/timeseries.csv").read_text(), (n / "run/timeseries.csv").read_text())
            rep.json(f"{stem}/metrics.json", (o / "run/metrics.json").read_text(), (n / "run/metrics.json").read_text())
            rep.csv(f"{stem}/compare/comparison.csv", (o / "compare/comparison.csv").read_text(), (n / "compare/comparison.csv").read_text())
            rep.json(f"{stem}/compare/comparison.json", (o / "compare/comparison.json").read_text(), (n / "compare/comparison.json").read_text())
            for k in kinds.split(","):
                rep.json(f"{stem}/compare/{k}/metrics.json", (o / f"compare/{k}/metrics.json").read_text(), (n / f"compare/{k}/metrics.json").read_text())
            g = GOLDEN / stem
            writes[g / "timeseries.csv.sha256"] = golden_csv((n / "run/timeseries.csv").read_text(), new_columns, a.commit)
            writes[g / "metrics.json"] = without_keys((n / "run/metrics.json").read_text(), new_keys)
            for name in ("comparison.json", "comparison.csv", "comparison.md"):
                writes[g / "compare" / name] = (n / "compare" / name).read_text()
            # The kinds' files are kept whole (they were written with every key).
            for k in kinds.split(","):
                writes[g / "compare" / k / "metrics.json"] = (n / f"compare/{k}/metrics.json").read_text()
        for stem, file, args in sweeps():
            texts = {}
            for tag, binary in (("old", a.old), ("new", a.new)):
                d = tmp / tag / f"sweep-{stem}-{file}"
                run(binary, ["sweep", SCENARIOS / f"{stem}.toml", *args, "--threads", "1", "--no-plots", "--out", d])
                texts[tag] = (d / "results.csv").read_text()
            rep.csv(f"{stem}/{file}", texts["old"], texts["new"])
            writes[GOLDEN / stem / file] = texts["new"]
    print(f"{'output':58} {'changed':>8} {'max rel':>9}  where")
    for label, changed, worst, where in rep.rows:
        print(f"{label:58} {changed:8d} {worst:9.2e}  {where}")
    for line in rep.work:
        print(f"work count: {line}")
    if rep.problems:
        print("\nproblems:")
        for p in rep.problems:
            print("  " + p)
        sys.exit(1)
    if a.write:
        for path, text in writes.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        print(f"\nwrote {len(writes)} golden files")


if __name__ == "__main__":
    main()
