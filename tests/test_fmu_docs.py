"""The documentation inside every FMU (documentation/index.html, its plot, model.png): generated
from the same declarations as the model description, checked against it, reproducible, and
covered by the freshness check."""

from __future__ import annotations

import shutil
import zipfile
from html.parser import HTMLParser
from xml.etree import ElementTree as ET

import pytest

from orchestrator.fmubuild.build import ROOT, SLAVES, fmu_path
from orchestrator.fmubuild.documentation import ICON, INDEX, PLOT, documentation_files, png_comment
from orchestrator.fmubuild.freshness import stale_files

pytestmark = pytest.mark.fmu


class _Table(HTMLParser):
    """The rows of the page's variable table, as lists of cell texts."""

    def __init__(self):
        super().__init__()
        self.rows: list[list[str]] = []
        self._in_table = self._cell = False

    def handle_starttag(self, tag, attrs):
        if tag == "table" and ("class", "variables") in attrs:
            self._in_table = True
        elif self._in_table and tag == "tr":
            self.rows.append([])
        elif self._in_table and tag in ("td", "th"):
            self._cell = True
            self.rows[-1].append("")

    def handle_endtag(self, tag):
        if tag == "table":
            self._in_table = False
        elif tag in ("td", "th"):
            self._cell = False

    def handle_data(self, data):
        if self._in_table and self._cell:
            self.rows[-1][-1] += data


def _read(fmu, name):
    with zipfile.ZipFile(fmu) as z:
        return z.read(name)


@pytest.mark.parametrize("slave", SLAVES, ids=[s.model for s in SLAVES])
def test_the_page_lists_every_variable_of_the_model_description_as_it_says(slave):
    fmu = fmu_path(slave.model)
    parser = _Table()
    parser.feed(_read(fmu, INDEX).decode("utf-8"))
    head, *rows = parser.rows
    col = {name: i for i, name in enumerate(head)}
    md = ET.fromstring(_read(fmu, "modelDescription.xml"))
    xml = [sv for sv in md.iter("ScalarVariable")]
    assert [r[col["name"]] for r in rows] == [sv.get("name") for sv in xml]
    for row, sv in zip(rows, xml):
        typed = next(iter(sv))
        assert row[col["causality"]] == sv.get("causality")
        assert row[col["variability"]] == (sv.get("variability") or "")
        assert row[col["type"]] == typed.tag
        assert row[col["unit"]] == typed.get("unit", "")
        assert row[col["start"]] == typed.get("start", "")
        assert row[col["min"]].lstrip("> ") == typed.get("min", "")
        assert row[col["max"]] == typed.get("max", "")
        assert row[col["description"]] == sv.get("description", "")


@pytest.mark.parametrize("slave", SLAVES, ids=[s.model for s in SLAVES])
def test_the_page_says_what_it_models_with_the_papers_numbers(slave):
    page = _read(fmu_path(slave.model), INDEX).decode("utf-8")
    for section in ("What it models", "Variables", "Steps", "What bad input gets", "Reference run"):
        assert f">{section}</h2>" in page
    assert '<img src="reference.png"' in page
    expected = {"QuarterCarPlant": ["m_c = 94.38 kg", "c_w = 152186 N/m", "F̂_f1 = 115 N"],
                "LinearMotorActuator": ["[[-320.402, 0], [250, -250]]", "F = 100 N/A"],
                "RoadProfile": ["ĥ = 2h = 4.5 cm", "<code>dt</code> = 0.001 s"],
                "SuspensionEstimator": ["c_w = 152186 N/m", "Kalman"],
                "AdaptiveSuspensionController": ["k_comf = [-7605.45, 21.25, 789.35, 364]", "±4000 N"]}
    for text in expected[slave.model]:
        assert text in page, text
    assert "2026" not in page and "generationDateAndTime" not in page  # no build date


@pytest.mark.parametrize("slave", SLAVES, ids=[s.model for s in SLAVES])
def test_the_images_are_pngs_with_their_data_digest_and_no_date(slave):
    for name in (PLOT, ICON):
        data = _read(fmu_path(slave.model), name)
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
        assert (png_comment(data) or "").startswith("sha256:")
        assert b"Software" not in data and b"Creation Time" not in data and b"tIME" not in data


def test_a_second_generation_gives_the_same_bytes(tmp_path):
    slave = next(s for s in SLAVES if s.model == "LinearMotorActuator")
    first = documentation_files(slave.script, slave.model, ROOT, "0123456789")
    assert first == documentation_files(slave.script, slave.model, ROOT, "0123456789")
    assert set(first) == {INDEX, PLOT, ICON}
    assert b"sources digest <code>0123456789</code>" in first[INDEX]


def _replace(fmu, out, name, data):
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info, data if info.filename == name else src.read(info.filename))


def test_the_freshness_check_covers_the_documentation(tmp_path):
    fmu = fmu_path("RoadProfile")
    assert not [p for p in stale_files(fmu) if "documentation" in p or ICON in p]
    page = _read(fmu, INDEX).replace(b"sampled at the communication points", b"sampled now and then")
    _replace(fmu, tmp_path / "RoadProfile.fmu", INDEX, page)
    assert f"{INDEX}: differs from what the sources generate" in stale_files(tmp_path / "RoadProfile.fmu")
    other = _read(fmu_path("LinearMotorActuator"), PLOT)  # a valid plot of other data
    (tmp_path / "b").mkdir()
    _replace(fmu, tmp_path / "b" / "RoadProfile.fmu", PLOT, other)
    assert f"{PLOT}: shows other data than the sources give" in stale_files(tmp_path / "b" / "RoadProfile.fmu")


def test_a_changed_declaration_changes_the_documentation(tmp_path):
    """The page follows the slave's declarations: a new description in the source is a stale FMU."""
    for pkg in ("plant_fmu", "controller_fmu"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    road = tmp_path / "plant_fmu" / "slaves" / "road_profile.py"
    road.write_text(road.read_text().replace('"amplitude factor"', '"amplitude factor of the road"'))
    slave = next(s for s in SLAVES if s.model == "RoadProfile")
    page = documentation_files(slave.script, slave.model, tmp_path, "0")[INDEX].decode()
    assert "<td>amplitude factor of the road</td>" in page
