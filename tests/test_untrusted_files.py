"""Loading a checkpoint never runs code from the file (torch.load(weights_only=True) + an
allow-list)."""

import os
import pickle

import numpy as np
import pytest
import torch

from thesis_rl.core import results


class _Payload:
    """Unpickling this calls os.system: what a crafted checkpoint would do."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("how", ["torch.save", "plain pickle"])
def test_a_crafted_pickle_payload_is_refused(tmp_path, how):
    marker, bad = tmp_path / "pwned", tmp_path / "evil.ckpt"
    state = {"step": 1, "agent": _Payload(marker)}
    if how == "torch.save":
        torch.save(state, bad)
    else:
        bad.write_bytes(pickle.dumps(state, protocol=2))  # legacy torch.load reads a bare pickle
    with pytest.raises(results.RunFileError, match=r"refused to load.*GLOBAL posix\.system"):
        results.load_checkpoint(bad)
    assert not marker.exists()  # the payload did not run


def test_what_the_library_writes_still_loads(tmp_path):
    state = {
        "tensor": torch.arange(3.0),
        "arrays": [(np.zeros(2), np.ones(3, np.float32))],
        "n": 2**80,
        "rng": np.random.default_rng(0).bit_generator.state,
        "torch_rng": torch.get_rng_state(),
        "opt": torch.optim.Adam([torch.nn.Parameter(torch.ones(2))]).state_dict(),
        "t": (1, "a", None),
    }
    results.save_checkpoint(tmp_path / "ok.ckpt", state)
    back = results.load_checkpoint(tmp_path / "ok.ckpt")
    assert back["n"] == 2**80 and back["t"] == (1, "a", None)
    np.testing.assert_array_equal(back["arrays"][0][1], np.ones(3, np.float32))
    assert torch.equal(back["torch_rng"], state["torch_rng"])


def test_no_torch_load_without_weights_only_in_the_library():
    from pathlib import Path

    src = Path(results.__file__).parent
    offenders = [
        f"{p.name}:{i}"
        for p in src.rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if "torch.load(" in line and "weights_only=True" not in line
    ]
    assert offenders == []
