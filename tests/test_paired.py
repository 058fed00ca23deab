"""``benchmarks/paired.py``: success of two configurations on the same images, with the exact
sign test on the images only one of them gets right."""
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import paired  # noqa: E402  (the benchmarks folder is not a package)


def _write(path, ranks):
    path.write_text("".join(json.dumps({"id": f"s{i}", "first_success": r}) + "\n" for i, r in enumerate(ranks)))
    return str(path)


def test_the_sign_test_matches_the_binomial_tails():
    assert paired.sign_test(0, 0) == 1.0
    assert paired.sign_test(5, 5) == 1.0
    assert paired.sign_test(10, 0) == pytest.approx(2 / 1024)
    assert paired.sign_test(9, 4) == pytest.approx(0.2668, abs=1e-4)


def test_only_the_images_one_side_gets_right_count(tmp_path, capsys):
    a = _write(tmp_path / "a.jsonl", [1, None, 2, None, 5, 1])
    b = _write(tmp_path / "b.jsonl", [1, 1, 1, None, None, 3])
    out = tmp_path / "out.json"
    assert paired.main([a, b, "--json", str(out)]) == 0
    r = json.loads(out.read_text())["ranks"]
    assert (r["@1"]["only_a"], r["@1"]["only_b"]) == (1, 2)      # s5 / s1, s2
    assert (r["@3"]["only_a"], r["@3"]["only_b"]) == (0, 1)      # s1
    assert (r["@10"]["only_a"], r["@10"]["only_b"]) == (1, 1)    # s4 / s1
    assert r["@1"]["a"] == pytest.approx(2 / 6) and r["@1"]["b"] == pytest.approx(3 / 6)
    assert "6 images" in capsys.readouterr().out
