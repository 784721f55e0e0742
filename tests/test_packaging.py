"""Packaging: a plain (non-editable) install finds models/ and systems/,
the build gives no setuptools warning, the license is declared once
(SPDX) and shipped, and ``vib2move --version`` says the installed
version."""

import importlib.metadata
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")   # Python >= 3.11

REPO = Path(__file__).resolve().parent.parent
#: What setuptools prints for a warning of its own (deprecations, "package
#: would be ignored", ...), in a verbose build log.
SETUPTOOLS_WARNING = re.compile(
    r"(SetuptoolsDeprecationWarning|SetuptoolsWarning|BuildBackendWarning"
    r"|Package would be ignored)")


def _pyproject():
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def test_license_is_an_spdx_string_and_the_license_file_matches():
    project = _pyproject()["project"]
    assert project["license"] == "BSD-3-Clause"
    assert project["license-files"] == ["LICENSE"]
    text = (REPO / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert "Copyright (c) 2026, the vib2move_drake developers" in text
    assert "Neither the name of the copyright holder" in text


def test_every_model_and_scenario_folder_is_a_listed_package():
    """setuptools warns "package would be ignored" for a folder under a
    mapped package that is not in ``packages``."""
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    for top, package in (("models", "vib2move_drake.models"),
                         ("systems", "vib2move_drake.systems")):
        folders = [p for p in (REPO / top).rglob("*") if p.is_dir()
                   and p.name != "__pycache__"]
        expected = {package} | {
            package + "." + ".".join(f.relative_to(REPO / top).parts)
            for f in folders}
        assert expected <= listed, sorted(expected - listed)


def test_version_option_prints_the_installed_version():
    result = subprocess.run(
        [sys.executable, "-m", "vib2move_drake.cli", "--version"],
        capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == (
        f"vib2move {importlib.metadata.version('vib2move-drake')}")


@pytest.mark.slow
def test_wheel_carries_models_and_systems_and_the_installed_package_finds_them(
        tmp_path):
    # PYTHONDONTWRITEBYTECODE only adds distutils' "byte-compiling is
    # disabled" notes to the log.
    env = {k: v for k, v in os.environ.items()
           if k != "PYTHONDONTWRITEBYTECODE"}
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps",
         "--no-build-isolation", "-v", "-w", str(tmp_path), str(REPO)],
        check=True, timeout=300, capture_output=True, text=True, env=env)
    warnings = [line for line in (build.stdout + build.stderr).splitlines()
                if SETUPTOOLS_WARNING.search(line)]
    assert warnings == []
    wheel = next(tmp_path.glob("vib2move_drake-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for source in list((REPO / "models").rglob("*")) + list(
            (REPO / "systems").rglob("*")):
        if source.is_file():
            assert f"vib2move_drake/{source.relative_to(REPO)}" in names
    assert any(n.endswith("entry_points.txt") for n in names)
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    metadata = zipfile.ZipFile(wheel).read(next(
        n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "License-Expression: BSD-3-Clause" in metadata

    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps",
                    "--quiet", "--target", str(target), str(wheel)],
                   check=True, timeout=300)
    probe = ("import vib2move_drake.resources as r, vib2move_drake.plates as p;"
             "print(r.models_dir()); print(r.systems_dir());"
             "print(p.get_plate(6).height_mm)")
    result = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path,
                            env={"PYTHONPATH": str(target)},
                            capture_output=True, text=True, timeout=120,
                            check=True)
    models, systems, height = result.stdout.split()
    assert Path(models) == target / "vib2move_drake" / "models"
    assert Path(systems) == target / "vib2move_drake" / "systems"
    assert float(height) == 160.0
