"""`zest config dump` / `zest config check`: output, exit codes, help text."""

import yaml
from typer.testing import CliRunner

from zestnav.cli.main import app
from zestnav.config import ZestConfig, config_from_dict, dump_config_yaml

runner = CliRunner()


def test_dump_prints_the_default_config():
    res = runner.invoke(app, ["config", "dump"])
    assert res.exit_code == 0, res.output
    assert res.stdout == dump_config_yaml()
    assert config_from_dict(yaml.safe_load(res.stdout)) == ZestConfig()
    assert "[paper]" in res.stdout


def test_dump_merges_a_file_and_writes_out(tmp_path):
    src = tmp_path / "in.yaml"
    src.write_text("mapping:\n  resolution_m: 0.2\n")
    out = tmp_path / "sub" / "out.yaml"
    res = runner.invoke(app, ["config", "dump", "-c", str(src), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "wrote" in res.stdout
    cfg = config_from_dict(yaml.safe_load(out.read_text()))
    assert cfg.mapping.resolution_m == 0.2 and cfg.mapping.max_range_m == 10.0
    assert sorted(p.name for p in out.parent.iterdir()) == ["out.yaml"]  # no temporary left


def test_dump_errors_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("risk:\n  confidence: 1.5\n")
    res = runner.invoke(app, ["config", "dump", "-c", str(bad)])
    assert res.exit_code == 2 and "risk.confidence" in res.output
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = runner.invoke(app, ["config", "dump", "-o", str(blocker / "out.yaml")])  # parent is a file
    assert res.exit_code == 2 and "--out" in res.output and "cannot write" in res.output


def test_check_ok_invalid_typo_missing(tmp_path):
    ok = tmp_path / "ok.yaml"
    ok.write_text("risk:\n  method: exact\n")
    res = runner.invoke(app, ["config", "check", str(ok)])
    assert res.exit_code == 0 and res.output.strip() == f"{ok}: ok"
    bad = tmp_path / "bad.yaml"
    bad.write_text("mapping:\n  resolution_m: -1\n")
    res = runner.invoke(app, ["config", "check", str(bad)])
    assert res.exit_code == 2 and "mapping.resolution_m" in res.output and "greater than 0" in res.output
    typo = tmp_path / "typo.yaml"
    typo.write_text("mapping:\n  max_rang_m: 5\n")
    res = runner.invoke(app, ["config", "check", str(typo)])
    assert res.exit_code == 2 and "mapping.max_rang_m" in res.output and "unknown key" in res.output
    res = runner.invoke(app, ["config", "check", str(tmp_path / "missing.yaml")])
    assert res.exit_code == 2 and "not found" in res.output


def test_help_texts():
    res = runner.invoke(app, ["config", "--help"])
    assert res.exit_code == 0 and "dump" in res.output and "check" in res.output
    res = runner.invoke(app, ["config", "dump", "--help"])
    assert res.exit_code == 0
    assert "[paper]" in res.output  # rich markup must not eat the tag
    assert "--config" in res.output and "--out" in res.output
    res = runner.invoke(app, ["config", "check", "--help"])
    assert res.exit_code == 0 and "exits 2" in " ".join(res.output.split())
