"""Two lipfit processes at once: shared inputs are only read, and a file being replaced while
another process reads it is seen whole, old or new, never a mixture."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.helpers import BOX, lipfit_script, sha

LIPFIT = lipfit_script()
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def test_two_processes_read_one_input_and_write_two_outputs(tmp_path, paper_data):
    before = sha(paper_data)
    outs = [tmp_path / f"m{k}.h5" for k in range(2)]
    procs = [subprocess.Popen([LIPFIT, "fit", str(paper_data), "--method", method, "-o", str(out)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV)
             for method, out in zip(("kirszbraun", "mcshane"), outs)]
    procs += [subprocess.Popen([LIPFIT, "info", str(paper_data), "--json"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, env=ENV) for _ in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    assert sha(paper_data) == before
    certs = subprocess.run([LIPFIT, "certify", *map(str, outs), "--json"], capture_output=True, text=True,
                           env=ENV, check=True).stdout
    assert '"kirszbraun"' in certs and '"mcshane"' in certs


READER = r"""
import sys, time
from lipfit.data.dataset import read_dataset
sizes = {int(s) for s in sys.argv[2].split(",")}
seen, t0 = set(), time.time()
while time.time() - t0 < float(sys.argv[3]):
    ds = read_dataset(sys.argv[1])[0]
    n = ds.x.shape[0]
    assert n in sizes and ds.y.shape[0] == n, n
    assert ds.design["n"] + 8 == n, (ds.design, n)   # attributes and arrays from the same write
    seen.add(n)
print(len(seen))
"""


def test_replacing_a_file_while_it_is_read(tmp_path):
    target = tmp_path / "data.h5"
    sizes = (200, 3000)

    def write(n: int) -> None:
        subprocess.run([LIPFIT, "sample", "--domain", str(BOX), "--grid", "2", "--n", str(n), "--seed", "1",
                        "-o", str(target)], check=True, env=ENV, capture_output=True)

    write(sizes[0])
    reader = subprocess.Popen([sys.executable, "-c", READER, str(target), ",".join(str(s + 8) for s in sizes),
                               "12"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    for k in range(6):
        write(sizes[(k + 1) % 2])
    out, err = reader.communicate(timeout=120)
    assert reader.returncode == 0, err
    assert int(out) >= 1
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]
