"""``reports/same_tensors.py``: the bit-for-bit policy comparison the commands scripts use after a retraining."""

from __future__ import annotations

import pytest
import torch

from tests.report_scripts import load_report_script


def _script():
    return load_report_script("same_tensors.py")


def test_equal_only_when_every_tensor_is_bit_for_bit_equal(tmp_path, capsys):
    same_tensors = _script()
    w = torch.arange(6, dtype=torch.float32).reshape(2, 3)
    paths = {}
    for name, state in {
        "a": {"w": w, "b": torch.zeros(2)},
        "copy": {"w": w.clone(), "b": torch.zeros(2)},
        "ulp": {"w": torch.nextafter(w, w + 1), "b": torch.zeros(2)},  # one ulp off in every element
        "fewer": {"w": w},
    }.items():
        paths[name] = tmp_path / f"{name}.zip"
        torch.save({"state_dict": state}, paths[name])
    assert same_tensors.main([str(paths["a"]), str(paths["copy"])]) == 0
    assert "every tensor equal: the 2 tensors" in capsys.readouterr().out
    assert same_tensors.main([str(paths["a"]), str(paths["ulp"])]) == 1
    assert same_tensors.main([str(paths["a"]), str(paths["fewer"])]) == 1
    assert "tensors DIFFER" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="give two policy files"):
        same_tensors.main([str(paths["a"])])
