"""What made a file: versions, command line, resolved options, seed, input checksums.

Stored in the ``/provenance`` group of every file lipfit writes, so a run can be repeated and a
pipeline stage can tell whether its inputs changed (sha256).
"""

from __future__ import annotations

import hashlib
import platform
import sys
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from lipfit._version import __version__

_LIBRARIES = ("numpy", "scipy", "h5py", "typer", "rich", "pyyaml", "torch")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def library_versions() -> dict[str, str]:
    """Versions of the libraries in use (torch only when a torch backend already imported it)."""
    out = {"python": platform.python_version()}
    for name in _LIBRARIES:
        if name == "torch" and "torch" not in sys.modules:
            continue
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


def cpu_description() -> str:
    """The CPU's model name, core count and widest vector unit (from /proc/cpuinfo where there
    is one): timings compare only on the same CPU, and float64 throughput differs about threefold
    between AVX2-only and AVX-512 Xeons."""
    import os

    model, flags = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key.strip() == "model name":
                    model = value.strip()
                elif key.strip() == "flags":
                    flags = set(value.split())
                    break
    except OSError:
        pass
    simd = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    return f"{model}, {os.cpu_count()} cores, {simd}"


def make_provenance(
    command: str,
    options: dict[str, Any],
    seed: int | None = None,
    inputs: dict[str, str] | None = None,
    plugin: dict[str, str] | None = None,
    argv: list[str] | None = None,
) -> dict[str, Any]:
    """A provenance record.  ``inputs`` maps each input file (or '-' for stdin) to its sha256;
    ``seed`` is the seed actually used (drawn and recorded when the user gave none)."""
    return {
        "lipfit_version": __version__,
        "command": command,
        "argv": list(sys.argv if argv is None else argv),
        "options": options,
        "seed": seed,
        "inputs": inputs or {},
        "plugin": plugin or {},
        "libraries": library_versions(),
    }
