"""An install carries the shipped presets as package data, and finds them from any folder."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_a_built_package_finds_its_presets_not_an_unrelated_presets_folder(tmp_path):
    site = tmp_path / "site"
    # setuptools' build step for a non-editable install: the files a wheel would hold
    subprocess.run([sys.executable, "-c", "from setuptools import setup; setup()", "-q", "build_py",
                    "--build-lib", str(site)], cwd=ROOT, check=True, capture_output=True)
    shipped = sorted(p.name for p in (ROOT / "presets").glob("*.toml"))
    assert sorted(p.name for p in (site / "tifluid" / "presets_data").glob("*.toml")) == shipped
    (site / "presets").mkdir()  # what another package may leave in site-packages
    (site / "presets" / "unrelated.toml").write_text('name = "unrelated"\n')
    code = ("import tifluid.config.presets as p; print(p.PRESET_DIR); print(p.resolve_path('paper'));"
            "print(' '.join(x.name for x in p.shipped()))")
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True,
                         capture_output=True, text=True).stdout.splitlines()
    assert Path(out[0]) == site / "tifluid" / "presets_data"
    assert Path(out[1]) == site / "tifluid" / "presets_data" / "paper.toml"
    assert out[2].split() == shipped


def test_the_checkout_uses_its_own_presets_folder():
    from tifluid.config import presets

    assert presets.PRESET_DIR == ROOT / "presets"
    assert presets.resolve_path("football") == ROOT / "presets" / "football.toml"
