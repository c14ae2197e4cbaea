"""The XLA CPU product behind vmapped seeds' lost throughput: the first layer's weight gradient, the 8192 rows of a
minibatch contracted, in the two orientations XLA may pick, unbatched and batched over 2 seeds (docs/performance.md):

    .venv/bin/python benchmarks/dot_orientation.py

``[12, 128]`` with the rows contracted (the slow one) against ``[128, 12]`` (the same numbers, transposed).
"""

from __future__ import annotations

import jax

from train_throughput import timed  # beside this file


def main() -> None:
    import packhunt  # noqa: F401  (its XLA flags)

    key = jax.random.PRNGKey(0)
    x, g_t = jax.random.normal(key, (8192, 12)), jax.random.normal(key, (128, 8192))  # inputs, gradient [out, rows]
    xs, gs_t = jax.random.normal(key, (2, 8192, 12)), jax.random.normal(key, (2, 128, 8192))
    slow = jax.jit(lambda x, g: jax.lax.dot_general(x, g, (((0,), (1,)), ((), ()))))  # [12, 128]
    fast = jax.jit(lambda x, g: jax.lax.dot_general(g, x, (((1,), (0,)), ((), ()))))  # [128, 12]
    slow2 = jax.jit(lambda x, g: jax.lax.dot_general(x, g, (((1,), (2,)), ((0,), (0,)))))  # [2, 12, 128]
    print(f"[12, 128] = x^T g, rows contracted: {1e3 * timed(slow, x, g_t, repeats=10):.2f} ms")
    print(f"[128, 12] = g x, the same numbers:   {1e3 * timed(fast, x, g_t, repeats=10):.2f} ms")
    print(f"[2, 12, 128], batched over 2 seeds:  {1e3 * timed(slow2, xs, gs_t, repeats=10):.2f} ms")


if __name__ == "__main__":
    main()
