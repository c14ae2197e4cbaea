"""Whether two checkpoints hold the same network parameters, bit for bit (and the largest difference if not).

    .venv/bin/python benchmarks/same_params.py runs/a/ckpt-00000003.ckpt runs/b/ckpt-00000003.ckpt

What two trees of the code train from the same command is the same run when this prints ``equal True``: how the
shipped seeds' frozen tree and main are checked against each other (docs/training.md).
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from flax import serialization

from packhunt.train import checkpoint


def leaves(path) -> list[np.ndarray]:
    """The parameter arrays of the checkpoint at ``path``, in the tree's order."""
    _, payload = checkpoint.read_header(path)
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(serialization.msgpack_restore(payload)["params"])]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    args = ap.parse_args(argv)
    a, b = leaves(args.a), leaves(args.b)
    same_shapes = len(a) == len(b) and all(x.shape == y.shape for x, y in zip(a, b))
    equal = same_shapes and all(np.array_equal(x, y) for x, y in zip(a, b))
    diff = max(float(np.max(np.abs(x.astype(np.float64) - y.astype(np.float64)))) for x, y in zip(a, b)) \
        if same_shapes else float("nan")
    print(f"{len(a)} and {len(b)} arrays; equal {equal}; largest difference {diff:g}")
    return 0 if equal else 1


if __name__ == "__main__":
    raise SystemExit(main())
