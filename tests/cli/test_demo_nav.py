"""``zest demo``: the simulated episode (default kind) exits 0 on success and writes its figure."""

from typer.testing import CliRunner

from zestnav.cli.main import app


def test_demo_nav_writes_its_figure_and_exits_zero(tmp_path):
    out = tmp_path / "demo"
    res = CliRunner().invoke(app, ["demo", "--scenario", "easy", "--episode", "0", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "success" in res.output
    png = out / "episode.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
