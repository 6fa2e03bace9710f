"""hwirl.reproduce() gives the report `hwirl reproduce` writes."""

import json

import numpy as np
import pytest

import hwirl
from conftest import run_cli

def cli_report(out):
    """`hwirl reproduce` through the CLI, its report.json."""
    run_cli("reproduce", "--out", str(out), "--no-strips")
    return json.loads((out / "report.json").read_text())


def means(report):
    """Every `mean` figure of a report, by its path."""
    found = {}

    def walk(x, path):
        if isinstance(x, dict):
            for k, v in x.items():
                if k == "mean" and isinstance(v, (int, float)):
                    found[path] = v
                else:
                    walk(v, f"{path}/{k}")
        elif isinstance(x, list):
            for i, v in enumerate(x):
                walk(v, f"{path}/{i}")

    walk(report, "")
    return found


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """One run of hwirl.reproduce() (with its images and generated keys) for the module."""
    out = tmp_path_factory.mktemp("py")
    return out, hwirl.reproduce(out=out)


def test_reproduce_equals_the_cli(reproduced, tmp_path):
    out, ours = reproduced
    theirs = cli_report(tmp_path / "cli")
    a, b = means(ours), means(theirs)
    assert len(a) > 19 and a.keys() == b.keys()
    for k in a:
        assert a[k] == b[k], k
    on_disk = json.loads((out / "report.json").read_text())
    assert means(on_disk) == a


def test_images_export_and_inspect(reproduced, tmp_path):
    out, _ = reproduced
    keys = out / "keys"
    policy = hwirl.highway.rule_policy("LN")
    data = hwirl.image.export(
        policy, keys / "hwirl.key", style="LN", sequence=3, version="1.2.3+4", path=tmp_path / "ln.hwi"
    )
    assert (tmp_path / "ln.hwi").read_bytes() == data
    seen = hwirl.image.inspect(data, keys / "hwirl.pub")
    assert seen["valid"] and seen["signature_checked"], seen
    assert seen["payload"]["style"] == "LN" and seen["header"]["sequence"] == 3
    assert seen["header"]["version"] == "1.2.3+4" and len(seen["header"]["hash"]) == 64
    assert data[:4] == bytes.fromhex("3db8f396"), "an MCUboot image"
    corrupted = bytearray(data)
    corrupted[len(data) // 2] ^= 0xFF
    bad = hwirl.image.inspect(bytes(corrupted), keys / "hwirl.pub")
    assert not bad["valid"] and bad["error"]
    with pytest.raises(ValueError):
        hwirl.image.export(np.full(5000, 7), keys / "hwirl.key")
    with pytest.raises(ValueError):
        hwirl.image.export(policy, tmp_path / "missing.key")
    with pytest.raises(ValueError):
        hwirl.image.export(policy, keys / "hwirl.key", version="+1.2.3")
    with pytest.raises(ValueError):
        hwirl.image.export(policy, keys / "hwirl.key", sequence=2**32)


def test_config_toml_reproduces_the_run(reproduced, tmp_path):
    out, ours = reproduced
    config = out / "config.toml"
    assert "gamma = 0.999" in config.read_text()
    again = hwirl.reproduce(config=config, out=tmp_path / "again", images=False)
    assert means(again) == means(ours)
    assert again["config"] == {**ours["config"], "output": {"strips": False, "images": False}}
