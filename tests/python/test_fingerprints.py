"""The densities of the benchmark scenes P, B and H at n = 32 and 64 after their full runs, as
hashes recorded before the engine's layout changed (fingerprints.json): a refactoring that claims
to keep behaviour keeps every one of them bit for bit. A change that means to alter results
regenerates the file (python tests/python/test_fingerprints.py --write) and says so."""

from __future__ import annotations

import hashlib
import json
import pathlib
import sys

import numpy as np
import pytest

from benchmarks import scenarios

FILE = pathlib.Path(__file__).with_name("fingerprints.json")
CASES = [(name, n) for name in ("P", "B", "H") for n in (32, 64)]


def density_hash(clay) -> str:
    """sha256 of the index box of the active cells and the densities over it (float32 bytes)."""
    bounds = clay.bounds()
    if bounds is None:
        return hashlib.sha256(b"empty").hexdigest()
    h = clay.voxel_size
    lo = tuple(int(round(v / h)) for v in bounds[0])
    hi = tuple(int(round(v / h)) for v in bounds[1])
    dense = np.ascontiguousarray(clay.to_dense(lo, hi), dtype=np.float32)
    digest = hashlib.sha256(np.asarray(lo + hi, dtype=np.int64).tobytes())
    digest.update(dense.tobytes())
    return digest.hexdigest()


def full_run(name: str, n: int) -> str:
    spec = scenarios.BUILDERS[name](n)
    clay, scene, tool = scenarios.build_scene(spec, scenarios.DEFAULT_THRESHOLD, scenarios.DEFAULT_CAP)
    for position in scenarios.positions(spec):
        scene.move_tool(tool, position=position)
    return density_hash(clay)


@pytest.mark.parametrize("name,n", CASES)
def test_full_run_densities_match_the_recorded_hash(name, n):
    recorded = json.loads(FILE.read_text())
    key = f"{name}({n})"
    assert full_run(name, n) == recorded[key], f"{key}: the densities after the full run changed"


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    FILE.write_text(json.dumps({f"{name}({n})": full_run(name, n) for name, n in CASES}, indent=1) + "\n")
