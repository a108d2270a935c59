"""full.sh's bridge to `lipfit sweep`.

    python sweep_io.py spec DATA TEST < experiments.txt > sweep.yaml
        one experiment a line ("NAME --method p2 --rho 0.1 ..."), $FIT_EXTRA added to every
        network fit; the spec's runs keep the names, and each model is certified on TEST.  A
        line's "--data FILE" fits that dataset instead of DATA (the data draws)
    python sweep_io.py collect SWEEP_DIR OUT JOBS
        hard-link each finished model to OUT/NAME.h5, write the sweep's certificate of it as
        OUT/certify_NAME.json (what `lipfit certify NAME.h5 --test TEST --json` prints, so
        report.sh need not certify it again) and append NAME, fit seconds, JOBS to
        OUT/fit_times.tsv (what report.sh and make_results.py read)
"""

from __future__ import annotations

import json
import os
import shlex
import sys
from pathlib import Path


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def options(args: list[str]) -> dict:
    """`lipfit fit` long options (--key value) as a mapping; paths stay as given."""
    out = {}
    it = iter(args)
    for flag in it:
        if not flag.startswith("--"):
            raise SystemExit(f"sweep_io: expected an option, got '{flag}'")
        out[flag[2:].replace("-", "_")] = _value(next(it))
    return out


def spec(data: str, test: str) -> None:
    extra = options(shlex.split(os.environ.get("FIT_EXTRA", "")))
    runs = []
    datasets = {"paper": os.path.abspath(data)}
    for line in sys.stdin:
        if not line.strip():
            continue
        name, *args = shlex.split(line)
        run = {"name": name, **options(args)}
        file = run.pop("data", data)
        dataset = "paper" if file == data else Path(file).stem
        datasets[dataset] = os.path.abspath(file)
        run["dataset"] = dataset
        if run["method"] != "kirszbraun":  # the exact extension has no network options
            run.update(extra)
        runs.append(run)
    effort = os.environ.get("CERTIFY_EXTRA", "").replace("--effort", "").strip() or "normal"
    doc = {"datasets": datasets, "runs": runs,
           "certify": {"test": os.path.abspath(test), "effort": effort}}
    print(json.dumps(doc, indent=1))  # JSON is YAML


def collect(sweep_dir: str, out: str, jobs: str) -> None:
    out_dir = Path(out)
    for path in sorted(Path(sweep_dir, "records").glob("*.json")):
        rec = json.loads(path.read_text())
        target = out_dir / f"{rec['task']}.h5"
        if rec.get("status") != "done" or target.exists():
            continue
        os.link(rec["model"], target)
        if rec.get("certify"):
            row = {**rec["certify"], "model": target.name}  # named as `lipfit certify` names it
            tmp = out_dir / f"certify_{rec['task']}.json.tmp"  # report.sh trusts a certify file it finds
            tmp.write_text(json.dumps([row], indent=1) + "\n")
            os.replace(tmp, out_dir / f"certify_{rec['task']}.json")
        with open(out_dir / "fit_times.tsv", "a") as fh:
            fh.write(f"{rec['task']}\t{round(rec['fit_seconds'])}\t{jobs}\n")


if __name__ == "__main__":
    commands = {"spec": spec, "collect": collect}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        sys.exit("usage: sweep_io.py spec DATA TEST < experiments | collect SWEEP_DIR OUT JOBS")
    commands[sys.argv[1]](*sys.argv[2:])
