"""The README's Python snippets run as written."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
CLIENT_TAG = "# readme: "  # blocks that need .venv-clients (SB3, RLlib): tests/test_clients.py runs them

def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


@pytest.mark.slow
def test_readme_python_snippets_run():
    """Every block but the ONNX one, which tests/test_export.py runs without JAX beside an exported model."""
    results = []
    for block in python_blocks():
        if "onnxruntime" in block or block.startswith(CLIENT_TAG):
            continue
        namespace: dict = {}
        exec(compile(block, str(README), "exec"), namespace)
        results.append(namespace)
    jax_api, pettingzoo, trained, vector = results[0], results[1], results[2], results[3]
    assert jax_api["obs"].shape == (4, 12, 12)
    assert pettingzoo["env"].agents == [] and pettingzoo["frame"].ndim == 3
    assert pettingzoo["infos"]["uav_0"]["outcome"] in ("success", "exposed", "timeout")
    assert trained["env"].decision_period == 5 and trained["env"].agents == []
    assert trained["infos"]["uav_0"]["outcome"] in ("success", "exposed", "timeout")
    assert vector["obs"].shape == (1024, 12)
