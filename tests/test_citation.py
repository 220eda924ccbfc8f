"""CITATION.cff: valid YAML of CFF 1.2.0 with the required keys, the package's version,
and the paper it reproduces among its references."""

from __future__ import annotations

import re
import tomllib

import pytest

from conftest import ROOT


def test_citation_names_the_package_version_and_the_paper():
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert cff["cff-version"] == "1.2.0" and cff["title"] == "chute-study"
    assert {"message", "authors"} <= set(cff) and cff["authors"]
    assert str(cff["version"]) == version
    paper = next(r for r in cff["references"] if r["type"] == "article")
    assert paper["doi"] == "10.1103/PhysRevE.87.022202" and paper["year"] == 2013
    assert all({"type", "title", "authors"} <= set(r) for r in cff["references"])
    assert re.fullmatch(r"\d+\.\d+\.\d+", version)
